# One image for the service, the Ray head and the Ray workers: the workers import the
# same robots/ and workers/ packages the service sends them, at the same Ray version.
FROM python:3.11-slim

# EGL/GL for MuJoCo's offscreen renderer (body pictures, gait videos), git for provenance,
# g++ for the compiled IMC step (built at the first start, cached in the container).
RUN apt-get update \
 && apt-get install -y --no-install-recommends libegl1 libgl1 libglib2.0-0 git g++ \
 && rm -rf /var/lib/apt/lists/*

WORKDIR /app
# torch first and pinned, so that botorch does not pull another build. Pass
# --build-arg TORCH_PIP_ARGS="--index-url <your CPU wheel index>" for a CPU-only image.
ARG TORCH_PIP_ARGS=""
RUN pip install --no-cache-dir ${TORCH_PIP_ARGS} torch==2.13.0

COPY pyproject.toml README.md ./
COPY robots ./robots
COPY workers ./workers
COPY db ./db
COPY service ./service
COPY api ./api
RUN pip install --no-cache-dir .

ENV MUJOCO_GL=egl \
    RAY_USAGE_STATS_ENABLED=0 \
    PYTHONUNBUFFERED=1
EXPOSE 8000
CMD ["nursery", "serve"]
