# PX4 SITL (Gazebo Classic, headless) with mavdq next to it. From the repository root:
#
#   docker compose -f docker/compose.px4.yaml up -d px4
#   docker compose -f docker/compose.px4.yaml run --rm mavdq fly missions/hover.yaml \
#       --connect udpin:0.0.0.0:14540 --arm
#
# SITL image: jonasvautherin/px4-gazebo-headless (https://github.com/JonasVautherin/px4-gazebo-headless,
# Docker Hub tags follow its vX.Y.Z git tags; its Dockerfile builds PX4 v1.14.2). Its
# entrypoint takes [HOST_API]: where PX4 sends the offboard link, UDP 14540.
name: mavdq-px4

services:
  px4:
    image: jonasvautherin/px4-gazebo-headless:${PX4_IMAGE_TAG:-1.14.2}
    # The image's own entrypoint, wrapped to set the parameters below once PX4 is up.
    entrypoint: ["/mavdq/start-with-params.sh"]
    # mavdq shares this container's network namespace, so PX4's offboard link goes to
    # 127.0.0.1:14540. For mavdq on the host instead (Linux): PX4_OFFBOARD_HOST=172.29.75.1,
    # the gateway of the network below. QGroundControl on the host gets UDP 14550 as usual
    # (the image sends it to its default gateway).
    command: ["${PX4_OFFBOARD_HOST:-127.0.0.1}"]
    environment:
      # COM_OF_LOSS_T 1.0 s: offboard fails over after 1 s without setpoints (PX4 default;
      #   mavdq accepts 0.2..2 s, configs/x650.yaml link.px4).
      # COM_RCL_EXCEPT stays as PX4 ships it (0): SITL has no RC, and PX4 ignores manual
      #   control that was already absent at arming (commander/failsafe/failsafe.cpp).
      PX4_MAVDQ_PARAMS: "COM_OF_LOSS_T=1.0"
      PX4_PARAM_WAIT_S: "300"
    volumes:
      - ./px4/start-with-params.sh:/mavdq/start-with-params.sh:ro
    # PX4's pxh shell exits (and PX4 with it) when its stdin closes.
    stdin_open: true
    tty: true
    networks: [sitl]

  mavdq:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: mavdq:local
    network_mode: "service:px4"
    depends_on: [px4]
    volumes:
      - ../configs:/home/mavdq/work/configs:ro
      - ../missions:/home/mavdq/work/missions:ro
      - flights:/home/mavdq/work/flights
    # `docker compose up` runs the checks; `run --rm mavdq fly ...` flies.
    command: ["preflight", "--connect", "udpin:0.0.0.0:14540", "--wait", "60"]

networks:
  sitl:
    ipam:
      config:
        - subnet: 172.29.75.0/24
          gateway: 172.29.75.1

volumes:
  flights:
