# The rotordaq binary in a small Debian image, for the Kubernetes Indexed
# Job of deploy/kubernetes/indexed-job.yaml (docs/datasets.md). Build from
# the repository root:
#
#   docker build -f deploy/kubernetes/Dockerfile -t REGISTRY/rotordaq:0.1.0 \
#     --build-arg ROTORDAQ_GIT_COMMIT=$(git rev-parse --short=12 HEAD) .
#
# (the build context has no .git: the commit, which `rotordaq --version`,
# every MCAP's metadata and the dataset card report, comes in this way).
#
# Build stage: the toolchain the repository is tested with (edition 2024
# needs 1.85 or later), on the same Debian release as the runtime so the
# binary's glibc matches.
FROM rust:1.95-slim-bookworm AS build
WORKDIR /src
# Everything `cargo build --release` reads: the manifest and lock file,
# the build script and the .proto it compiles, the sources, the files the
# binary embeds with include_str! (assets/, configs/, schemas/), and the
# bench targets Cargo.toml declares (cargo refuses a manifest whose
# [[bench]] files are missing).
COPY Cargo.toml Cargo.lock build.rs ./
COPY src ./src
COPY schemas ./schemas
COPY configs ./configs
COPY assets ./assets
COPY benches ./benches
# Without the debug info Cargo.toml keeps for profiling (a smaller image).
ENV CARGO_PROFILE_RELEASE_DEBUG=0 CARGO_PROFILE_RELEASE_STRIP=true
ARG ROTORDAQ_GIT_COMMIT=unknown
ENV ROTORDAQ_GIT_COMMIT=$ROTORDAQ_GIT_COMMIT
RUN cargo build --release --locked --bin rotordaq

FROM debian:bookworm-slim
COPY --from=build /src/target/release/rotordaq /usr/local/bin/rotordaq
# The example configs and sweeps (`base` paths are relative to the sweep).
COPY --from=build /src/configs /usr/share/rotordaq/configs
RUN useradd --uid 10001 --create-home rotordaq
USER 10001
WORKDIR /home/rotordaq
ENTRYPOINT ["rotordaq"]
CMD ["--help"]
