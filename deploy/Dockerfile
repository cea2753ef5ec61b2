# Image of the `sim` binary with the bundled worlds and robots, for cluster runs
# (Kubernetes: deploy/k8s/; SLURM nodes can use it through Apptainer/Singularity too).
#   docker build -f deploy/Dockerfile -t bliss-sim .
FROM rust:1-bookworm AS build
RUN apt-get update -qq && apt-get install -y --no-install-recommends \
      cmake libclang-dev libfontconfig1-dev pkg-config && rm -rf /var/lib/apt/lists/*
WORKDIR /src
COPY . .
RUN cargo build --release --bin sim

FROM debian:bookworm-slim
RUN apt-get update -qq && apt-get install -y --no-install-recommends \
      libfontconfig1 fonts-dejavu-core libstdc++6 libgomp1 && rm -rf /var/lib/apt/lists/*
WORKDIR /bliss
COPY --from=build /src/target/release/sim /usr/local/bin/sim
COPY worlds worlds
COPY robots robots
ENTRYPOINT ["sim"]
