# plc-runtime in a container: the default project on the simulated plant, Modbus TCP on
# 5020 and OPC UA on 4840, listening on all interfaces of the container.
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1

RUN groupadd --gid 10001 plc \
    && useradd --create-home --uid 10001 --gid 10001 --shell /usr/sbin/nologin plc
WORKDIR /app
COPY --chown=plc:plc . /app

# the README's install
RUN pip install -e ".[test]"

USER 10001:10001
# asyncua's standard address space, cached now so that every start is a fast one
RUN python -m plc_runtime.comm.opcua.aspace
EXPOSE 5020 4840

# asks the running runtime over loopback (Modbus): RUN state and the scan advancing
HEALTHCHECK --interval=15s --timeout=5s --start-period=20s --retries=3 \
    CMD ["plc-runtime", "health", "--config", "plc_runtime/default_project/hmi_tags.yaml", "--host", "127.0.0.1", "--port", "5020"]

CMD ["plc-runtime", "run", "--config", "plc_runtime/default_project/hmi_tags.yaml", "--host", "0.0.0.0", "--data-dir", "/home/plc/data"]
