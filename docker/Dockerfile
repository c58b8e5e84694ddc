# syntax=docker/dockerfile:1
# mavdq itself: slim and non-root. Build from the repository root:
#   docker build -f docker/Dockerfile -t mavdq:local .
# The build context is filtered by docker/Dockerfile.dockerignore (BuildKit).
# Build stage: the install compiles the mock's physics kernel with mypyc (setup.py),
# so it needs a C compiler; the image below gets the finished virtualenv only.
FROM python:3.11-slim AS build
RUN apt-get update \
    && apt-get install -y --no-install-recommends gcc libc6-dev \
    && rm -rf /var/lib/apt/lists/*
ENV PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    PATH=/opt/venv/bin:$PATH
RUN python -m venv /opt/venv
WORKDIR /opt/mavdq-src
COPY pyproject.toml setup.py README.md MANIFEST.in ./
COPY src ./src
# shipped inside the wheel as package data, so `mavdq fly hover` works from any folder
COPY configs ./configs
COPY missions ./missions
# The README installs with `pip install -e '.[dev]'` (an editable checkout with the test
# tools). This image installs the same package non-editable, without the dev extra:
# nobody edits the source inside the container, so it needs neither pytest/ruff nor a
# link back to a source tree; `pip install .` builds the wheel into the virtualenv.
RUN pip install .

FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    PATH=/opt/venv/bin:$PATH

RUN useradd --create-home --uid 1000 --shell /usr/sbin/nologin mavdq
COPY --from=build /opt/venv /opt/venv

# mavdq finds configs/ and missions/ relative to the working directory (the compose
# files mount the repository's copies over these, read-only).
WORKDIR /home/mavdq/work
COPY --chown=mavdq:mavdq configs ./configs
COPY --chown=mavdq:mavdq missions ./missions
RUN install -d -o mavdq -g mavdq flights

USER mavdq
ENTRYPOINT ["mavdq"]
CMD ["--help"]
