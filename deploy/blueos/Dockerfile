# BlueOS extension: the seaskin gateway on a Blue Robotics vehicle (edge install, no torch).
# Build from the repository root:
#   docker buildx build --platform linux/arm/v7,linux/arm64/v8,linux/amd64 \
#       -f deploy/blueos/Dockerfile -t seaskin/blueos-seaskin:0.1.0 .
# Install in BlueOS: Extensions -> Installed -> "+", image seaskin/blueos-seaskin, tag 0.1.0,
# with the permissions below (host network: the skins' can0 and the vehicle's Zenoh
# router and MAVLink router are on the host).
FROM python:3.11-slim-bookworm

RUN apt-get update \
    && apt-get install -y --no-install-recommends iproute2 \
    && rm -rf /var/lib/apt/lists/*

WORKDIR /src
COPY pyproject.toml README.md ./
COPY gateway ./gateway
COPY firmware-sim ./firmware-sim
COPY host ./host
COPY models ./models
RUN pip install --no-cache-dir ".[edge]" \
    && python -c "import importlib.util, sys; sys.exit(importlib.util.find_spec('torch') is not None)" \
    && mkdir -p /opt/seaskin && cp -r models /opt/seaskin/ \
    && rm -rf /src
COPY deploy/blueos/blueos.toml /usr/share/seaskin/blueos.toml
COPY deploy/blueos/entrypoint.sh /usr/local/bin/seaskin-entrypoint
RUN chmod 0755 /usr/local/bin/seaskin-entrypoint

ENV PYTHONUNBUFFERED=1 OMP_NUM_THREADS=1
WORKDIR /var/lib/seaskin

LABEL version="0.1.0"
# the page BlueOS's sidebar opens (GET /register_service on this port; docs/blueos.md)
EXPOSE 9341
LABEL permissions='\
{\
  "NetworkMode": "host",\
  "HostConfig": {\
    "NetworkMode": "host",\
    "PortBindings": {"9341/tcp": [{"HostPort": "9341"}]},\
    "CapAdd": ["NET_ADMIN"],\
    "RestartPolicy": {"Name": "unless-stopped"},\
    "Memory": 314572800,\
    "NanoCpus": 800000000,\
    "Binds": [\
      "/usr/blueos/extensions/seaskin:/etc/seaskin",\
      "/usr/blueos/userdata/seaskin:/var/lib/seaskin"\
    ],\
    "LogConfig": {"Type": "json-file", "Config": {"max-size": "10m", "max-file": "3"}}\
  }\
}'
LABEL authors='[\
  {"name": "seaskin engineering", "email": "engineering@seaskin.example"}\
]'
LABEL company='{\
  "about": "A sense of touch for underwater grippers",\
  "name": "seaskin",\
  "email": "support@seaskin.example"\
}'
LABEL type="device-integration"
LABEL tags='["gripper", "sensor", "force-torque", "tactile"]'
LABEL readme="https://raw.githubusercontent.com/seaskin/seaskin/{tag}/docs/blueos.md"
LABEL links='{\
  "source": "https://github.com/seaskin/seaskin",\
  "support": "https://github.com/seaskin/seaskin/issues"\
}'
LABEL requirements="core >= 1.4"

ENTRYPOINT ["/usr/local/bin/seaskin-entrypoint"]
