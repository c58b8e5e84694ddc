# ArduPilot Copter SITL with mavdq next to it. From the repository root:
#
#   docker compose -f docker/compose.ardupilot.yaml up -d ardupilot
#   docker compose -f docker/compose.ardupilot.yaml run --rm mavdq fly missions/hover.yaml \
#       --connect tcp:127.0.0.1:5760 --arm
#
# SITL image: ubcuas/uasitl (https://github.com/ubcuas/UASITL, x86/Dockerfile: ArduPilot's
# own waf build of Copter at a release tag, sim_vehicle.py without MAVProxy). Tags are
# copter-X.Y.Z (x86) and copter-arm-X.Y.Z. Copter >= 4.2 is needed for body-rate
# SET_ATTITUDE_TARGET; radarku/ardupilot-sitl, the other common image, ships Copter
# 3.6/4.0 and is too old for mavdq.
name: mavdq-ardupilot

services:
  ardupilot:
    image: ubcuas/uasitl:${ARDUPILOT_IMAGE_TAG:-copter-4.5.1}
    working_dir: /sitl
    # The image's sim_vehicle.py call, plus mavdq's parameters (docker/ardupilot/mavdq.parm:
    # GUID_OPTIONS=8, GUID_TIMEOUT=1) and SERIAL1 sent to QGroundControl on the host's UDP 14550 (the
    # gateway of the network below; SITL's udpclient takes an IP address).
    # SERIAL0 is TCP 5760, where mavdq connects; SITL waits for that connection to start.
    # sim_vehicle.py runs the SITL binary in the background and logs it to
    # /tmp/ArduCopter.log (no terminal in a container: Tools/autotest/run_in_terminal_window.sh).
    entrypoint:
      - /vehicle/Tools/autotest/sim_vehicle.py
      - --vehicle=ArduCopter
      - --frame=quad
      - -I0
      - --custom-location=-35.363261,149.165230,584,353
      - -w
      - --speedup=1
      - --no-rebuild
      - --no-mavproxy
      - --add-param-file=/mavdq/mavdq.parm
      - --sitl-instance-args=--serial1=udpclient:${GCS_HOST:-172.29.76.1}:14550
    volumes:
      - ./ardupilot/mavdq.parm:/mavdq/mavdq.parm:ro
    ports:
      - "5760:5760"   # SERIAL0: mavdq on the host instead (mavdq ... --connect tcp:127.0.0.1:5760)
      - "5763:5763"   # SERIAL2 (SITL's tcp:3): a second GCS over TCP
    networks: [sitl]

  mavdq:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: mavdq:local
    network_mode: "service:ardupilot"
    depends_on: [ardupilot]
    volumes:
      - ../configs:/home/mavdq/work/configs:ro
      - ../missions:/home/mavdq/work/missions:ro
      - flights:/home/mavdq/work/flights
    # `docker compose up` runs the checks (ArduPilot SITL needs ~40 s for its EKF);
    # `run --rm mavdq fly ...` flies.
    command: ["preflight", "--connect", "tcp:127.0.0.1:5760", "--wait", "90"]

networks:
  sitl:
    ipam:
      config:
        - subnet: 172.29.76.0/24
          gateway: 172.29.76.1

volumes:
  flights:
