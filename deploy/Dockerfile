# The socrates image: one binary, every service. Built from a binary compiled on the host
# (`cargo build --release -p socrates`), so the image build needs no toolchain or network.
# The deployment issue extends this (perception with ONNX Runtime, certificates, healthchecks).
FROM debian:bookworm-slim
COPY target/release/socrates /usr/local/bin/socrates
COPY maps /opt/socrates/maps
COPY deploy/zenoh /opt/socrates/deploy/zenoh
WORKDIR /opt/socrates
ENV SOCRATES_MAPS=/opt/socrates/maps
ENTRYPOINT ["/usr/local/bin/socrates"]
