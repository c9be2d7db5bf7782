# nursery on a Ray cluster: the service (REST API, dashboard, the only writer of its
# SQLite file), a Ray head, and Ray workers that scale:
#
#   docker compose up --build --scale ray-worker=4
#
# Workers on other machines join the head with `ray start --address=<head-host>:6379`
# (same image or the same nursery and Ray versions); see the README.
name: nursery

x-nursery-image: &nursery-image
  build: .
  image: nursery:latest

services:
  ray-head:
    <<: *nursery-image
    # The head schedules but runs no experiment itself (num-cpus 0): workers do.
    command: >-
      ray start --head --port=6379 --num-cpus=0 --dashboard-host=0.0.0.0
      --disable-usage-stats --block
    environment:
      RAY_AUTH_MODE: disabled
    ports:
      - "127.0.0.1:6379:6379"
      - "127.0.0.1:8265:8265"
    shm_size: 2gb
    healthcheck:
      test: ["CMD", "ray", "status", "--address=127.0.0.1:6379"]
      interval: 10s
      retries: 12

  ray-worker:
    <<: *nursery-image
    # One CPU per experiment: a worker offers all of its container's CPUs.
    command: ray start --address=ray-head:6379 --disable-usage-stats --block
    environment:
      RAY_AUTH_MODE: disabled
    depends_on:
      ray-head:
        condition: service_healthy
    shm_size: 2gb

  service:
    <<: *nursery-image
    command: nursery serve
    environment:
      RAY_ADDRESS: ray-head:6379
      RAY_AUTH_MODE: disabled
      NURSERY_DB_URL: sqlite:////data/nursery.db
      # Inside the container the service listens on every interface; the port is
      # published on the host's loopback only. Set NURSERY_TOKEN before exposing it.
      NURSERY_HOST: 0.0.0.0
      NURSERY_PORT: "8000"
      # Passed on only when set in the shell: an empty token refuses to start.
      NURSERY_TOKEN:
    ports:
      - "127.0.0.1:8000:8000"
    volumes:
      - nursery-data:/data
    depends_on:
      ray-head:
        condition: service_healthy

volumes:
  nursery-data:
