//! Why a robot description (TOML parameters or URDF) cannot be used.

/// A robot file that cannot be used, with the file it came from.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{path}: {kind}")]
pub struct RobotError {
    /// The robot TOML or URDF file.
    pub path: String,
    pub kind: RobotErrorKind,
}

/// What is wrong with a robot description.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RobotErrorKind {
    #[error("cannot read file: {0}")]
    Io(String),
    #[error("malformed robot TOML: {0}")]
    Toml(String),
    #[error("parameter `{field}` = {value}: {reason}")]
    Param {
        field: &'static str,
        value: String,
        reason: &'static str,
    },
    #[error("malformed URDF: {0}")]
    UrdfParse(String),
    #[error("two links are named '{0}'")]
    DuplicateLink(String),
    #[error("joint '{joint}' names an unknown {role} link '{link}'")]
    UnknownLink {
        joint: String,
        role: &'static str,
        link: String,
    },
    #[error("link '{link}' is the child of two joints ('{first}' and '{second}')")]
    TwoParents {
        link: String,
        first: String,
        second: String,
    },
    #[error("the joints form a cycle (no root link: every link is some joint's child)")]
    Cycle,
    #[error("more than one root link: '{first}' and '{second}' are nobody's child")]
    TwoRoots { first: String, second: String },
    #[error("joint '{joint}' has type {kind}, which a snake does not have (supported: revolute, fixed)")]
    UnsupportedJoint { joint: String, kind: String },
    #[error("link '{link}' has no mass (a link moved by a joint needs an <inertial> with mass > 0)")]
    Massless { link: String },
    #[error("link '{link}': {reason}")]
    BadLink { link: String, reason: String },
    #[error("joint '{joint}': {reason}")]
    BadJoint { joint: String, reason: String },
    #[error("not a serial chain: link '{link}' has {count} moving child joints")]
    NotAChain { link: String, count: usize },
    #[error("the robot has no moving joint: a snake needs at least one junction")]
    NoJunction,
    #[error("scan sensor frame '{0}' is not a link of the URDF")]
    UnknownSensor(String),
}
