# A small lab: two runtimes on the simulated plant and a Modbus poller that logs the flow.
#   docker compose up --build
# plc1: Modbus 127.0.0.1:5020, OPC UA 127.0.0.1:4840 on the host; plc2: 5021 and 4841.
services:
  plc1:
    build: .
    image: plc-runtime:latest
    command: ["plc-runtime", "run", "--config", "plc_runtime/default_project/hmi_tags.yaml", "--host", "0.0.0.0",
              "--data-dir", "/home/plc/data"]
    ports:
      - "127.0.0.1:5020:5020"
      - "127.0.0.1:4840:4840"
    volumes:
      - plc1-data:/home/plc/data

  plc2:
    image: plc-runtime:latest
    depends_on: [plc1]
    command: ["plc-runtime", "run", "--config", "plc_runtime/default_project/hmi_tags.yaml", "--host", "0.0.0.0",
              "--data-dir", "/home/plc/data"]
    ports:
      - "127.0.0.1:5021:5020"
      - "127.0.0.1:4841:4840"
    volumes:
      - plc2-data:/home/plc/data

  poller:
    image: plc-runtime:latest
    depends_on:
      plc1:
        condition: service_healthy
    # reads the flow and pressure of plc1 over Modbus TCP once a second and logs them
    command: ["plc-runtime", "read", "--config", "plc_runtime/default_project/hmi_tags.yaml", "--host", "plc1",
              "--port", "5020", "--every", "1", "spray.flow_pv", "spray.pressure_pv"]

volumes:
  plc1-data:
  plc2-data:
