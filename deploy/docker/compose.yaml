# The CSTR plant network as containers, one per service, on one Docker host:
#
#   docker build -f deploy/docker/Dockerfile -t cstr:0.1.0 .      (from the repository root)
#   docker compose -f deploy/docker/compose.yaml up -d
#   docker compose -f deploy/docker/compose.yaml exec supervisor cstrctl --domain 42 status
#
# Transport: UDPv4 only (FASTRTPS_DEFAULT_PROFILES_FILE=cstr_qos.xml), chosen over shared
# memory with ipc: host, so the containers stay isolated and the setup is the same as across
# real hosts. Discovery: two discovery servers (primary and backup) at fixed addresses of the
# private network, every participant a client of both through ROS_DISCOVERY_SERVER; no multicast
# is needed. Configs: deploy/config/*.toml baked into the image (mount your own over
# /opt/cstr/deploy/config to change them). Health: every service's loop thread rewrites
# /tmp/cstr.health each second (--health-file); the healthcheck fails when the file is older
# than 10 s (a stuck loop), and `docker ps` shows the container unhealthy. Docker itself does not
# restart an unhealthy container (docs/operations.md, "Health"). Checked statically by
# scripts/check_deploy.sh.
name: cstr

x-cstr-service: &cstr-service
  image: cstr:0.1.0
  restart: always
  init: true
  stop_signal: SIGTERM
  stop_grace_period: 15s
  environment: &cstr-env
    FASTRTPS_DEFAULT_PROFILES_FILE: /opt/cstr/deploy/qos/cstr_qos.xml
    ROS_DISCOVERY_SERVER: "172.28.20.10:11811;172.28.20.11:11811"
  depends_on:
    - discovery-0
    - discovery-1
  networks:
    - plantnet
  healthcheck:
    # $$: compose's escape of $. Age of the health file in seconds, below 10.
    test: ["CMD-SHELL", "test $$(( $$(date +%s) - $$(stat -c %Y /tmp/cstr.health) )) -lt 10"]
    interval: 5s
    timeout: 3s
    retries: 3
    start_period: 30s

services:
  discovery-0:
    image: cstr:0.1.0
    build:
      context: ../..
      dockerfile: deploy/docker/Dockerfile
    restart: always
    init: true
    # As cstr-discovery.service: the clients' profiles file (the image's ENV) is not the server's.
    command: ["env", "-u", "FASTRTPS_DEFAULT_PROFILES_FILE", "fastdds", "discovery", "-i", "0", "-l", "172.28.20.10", "-p", "11811"]
    networks:
      plantnet:
        ipv4_address: 172.28.20.10

  discovery-1:
    image: cstr:0.1.0
    restart: always
    init: true
    # A second SERVER, not a BACKUP (-b): with Fast DDS 2.9.1 a BACKUP server left alone does
    # not take back clients returning after a partition (docs/operations.md).
    command: ["env", "-u", "FASTRTPS_DEFAULT_PROFILES_FILE", "fastdds", "discovery", "-i", "1", "-l", "172.28.20.11", "-p", "11811"]
    networks:
      plantnet:
        ipv4_address: 172.28.20.11

  plant:
    <<: *cstr-service
    command: ["cstr-plant", "--config", "/opt/cstr/deploy/config/plant.toml", "--domain", "42", "--health-file", "/tmp/cstr.health"]

  controller-pid:
    <<: *cstr-service
    command: ["cstr-controller", "--config", "/opt/cstr/deploy/config/controller-pid.toml", "--domain", "42", "--health-file", "/tmp/cstr.health"]

  controller-hybrid:
    <<: *cstr-service
    command: ["cstr-controller", "--config", "/opt/cstr/deploy/config/controller-hybrid.toml", "--domain", "42", "--health-file", "/tmp/cstr.health"]

  supervisor:
    <<: *cstr-service
    command: ["cstr-supervisor", "--config", "/opt/cstr/deploy/config/supervisor.toml", "--domain", "42", "--health-file", "/tmp/cstr.health"]

  historian:
    <<: *cstr-service
    restart: on-failure
    # --config before the subcommand: the file has a [record] table.
    command: ["cstr-historian", "--config", "/opt/cstr/deploy/config/historian.toml", "record", "--domain", "42", "--health-file", "/tmp/cstr.health"]
    volumes:
      - historian-data:/var/lib/cstr

networks:
  plantnet:
    driver: bridge
    ipam:
      config:
        - subnet: 172.28.20.0/24

volumes:
  historian-data:
