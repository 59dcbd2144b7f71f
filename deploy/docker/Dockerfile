# syntax=docker/dockerfile:1
# The CSTR control services on Debian 12, every package from Debian's apt. Build from the
# repository root (the context is the checkout; deploy/docker/Dockerfile.dockerignore keeps the
# build trees out of it):
#
#   docker build -f deploy/docker/Dockerfile -t cstr:0.1.0 .
#   docker compose -f deploy/docker/compose.yaml up -d          (deploy/docker/compose.yaml)
#
# One image for every service; the command picks the executable (cstr-plant, cstr-controller,
# cstr-supervisor, cstr-historian, cstrctl, fastdds discovery). Participants use UDPv4 only
# (FASTRTPS_DEFAULT_PROFILES_FILE=cstr_qos.xml): no shared memory between containers, so no
# --ipc=host is needed. Docker does not run on the project's machines: this file is checked
# statically by scripts/check_deploy.sh (docs/operations.md, "Containers").

# --- build: the packages of scripts/setup.sh (the developers' and CI's list), then the services ---
FROM debian:12 AS build
SHELL ["/bin/bash", "-o", "pipefail", "-c"]
WORKDIR /opt/cstr
COPY scripts/setup.sh scripts/setup.sh
RUN scripts/setup.sh && rm -rf /var/lib/apt/lists/*
COPY CMakeLists.txt CMakePresets.json ./
COPY cmake cmake
COPY idl idl
COPY common common
COPY services services
COPY deploy deploy
COPY docs docs
# The executables find their libraries through their build RPATH (/opt/cstr/build/lib): the
# runtime stage keeps the same paths.
RUN cmake -S . -B build -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCSTR_BUILD_TESTS=OFF \
 && cmake --build build -j"$(nproc)" --target cstr-plant cstr-controller cstr-supervisor cstrctl cstr-historian

# --- runtime: the shared libraries the executables link against, the discovery server, gnuplot ---
FROM debian:12-slim
SHELL ["/bin/bash", "-o", "pipefail", "-c"]
RUN apt-get update \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
      libfastrtps2.9 libfastcdr1 libfoonathan-memory0.7.2 libtinyxml2-9 libssl3 \
      libsundials-cvode6 libsundials-nvecserial6 libsundials-sunlinsol3 libsundials-sunmatrix4 \
      libspdlog1.10 libfmt9 libsqlite3-0 libzstd1 \
      libprometheus-cpp-core1.0 libprometheus-cpp-pull1.0 libcivetweb1 \
      libsystemd0 libcap2 libgcrypt20 libgpg-error0 liblz4-1 liblzma5 libmodbus5 \
      fastdds-tools python3 gnuplot-nox \
 && rm -rf /var/lib/apt/lists/*
RUN groupadd --system cstr \
 && useradd --system --gid cstr --home-dir /var/lib/cstr --create-home --shell /usr/sbin/nologin cstr
COPY --from=build /opt/cstr/build/bin /opt/cstr/build/bin
COPY --from=build /opt/cstr/build/lib /opt/cstr/build/lib
COPY --from=build /opt/cstr/build/share /opt/cstr/build/share
COPY --from=build /opt/cstr/deploy /opt/cstr/deploy
COPY --from=build /opt/cstr/docs /opt/cstr/docs
ENV PATH=/opt/cstr/build/bin:$PATH \
    FASTRTPS_DEFAULT_PROFILES_FILE=/opt/cstr/deploy/qos/cstr_qos.xml
USER cstr
WORKDIR /var/lib/cstr
VOLUME ["/var/lib/cstr"]
CMD ["cstr-plant", "--help"]
