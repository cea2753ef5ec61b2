//! Exact, lossless serde for `f64` fields that may be NaN or infinite.
//!
//! JSON has no NaN or ∞: `serde_json` writes them as `null`, which reads back as neither.
//! With `#[serde(with = "bliss_planner::serde_float")]` a finite value is written as a
//! number (shortest round-trip form, so it reads back bit for bit) and a non-finite one as
//! the string `"NaN"`, `"inf"` or `"-inf"`; `null` reads as NaN (older files).

use serde::{Deserialize, Deserializer, Serializer};

pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
    if v.is_finite() {
        s.serialize_f64(*v)
    } else if v.is_nan() {
        s.serialize_str("NaN")
    } else if *v > 0.0 {
        s.serialize_str("inf")
    } else {
        s.serialize_str("-inf")
    }
}

pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Repr {
        Number(f64),
        Text(String),
        Null(()),
    }
    match Repr::deserialize(d)? {
        Repr::Number(v) => Ok(v),
        Repr::Null(()) => Ok(f64::NAN),
        Repr::Text(t) => match t.as_str() {
            "NaN" => Ok(f64::NAN),
            "inf" => Ok(f64::INFINITY),
            "-inf" => Ok(f64::NEG_INFINITY),
            other => Err(serde::de::Error::custom(format!(
                "expected a number, \"NaN\", \"inf\" or \"-inf\", got \"{other}\""
            ))),
        },
    }
}

#[cfg(test)]
mod tests {
    use serde::{Deserialize, Serialize};

    #[derive(Serialize, Deserialize, Debug)]
    struct T {
        #[serde(with = "super")]
        v: f64,
    }

    #[test]
    fn every_value_reads_back_bit_for_bit() {
        for v in [
            0.0,
            -0.0,
            1.0 / 3.0,
            1e-300,
            f64::MAX,
            f64::MIN_POSITIVE,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
        ] {
            let text = serde_json::to_string(&T { v }).unwrap();
            let back: T = serde_json::from_str(&text).unwrap();
            assert!(
                back.v.to_bits() == v.to_bits() || (v.is_nan() && back.v.is_nan()),
                "{v} → {text} → {}",
                back.v
            );
        }
        // Arbitrary bit patterns (a float parser that is not correctly rounded misses some).
        let mut bits = 0x9e37_79b9_7f4a_7c15u64;
        for _ in 0..20_000 {
            bits = bits
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            let v = f64::from_bits(bits >> 2);
            let back: T = serde_json::from_str(&serde_json::to_string(&T { v }).unwrap()).unwrap();
            assert_eq!(back.v.to_bits(), v.to_bits(), "{v:e}");
        }
        let old: T = serde_json::from_str(r#"{"v": null}"#).unwrap();
        assert!(old.v.is_nan());
        assert!(serde_json::from_str::<T>(r#"{"v": "lots"}"#).is_err());
    }
}
