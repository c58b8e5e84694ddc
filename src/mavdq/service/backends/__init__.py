"""The adapters a flight runs on (:mod:`mavdq.service.backend`): mavdq's own MAVLink link
(:mod:`.mavlink`) and MAVSDK (:mod:`.mavsdk`, imported only when asked for)."""
