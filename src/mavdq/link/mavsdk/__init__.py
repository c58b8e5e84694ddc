"""One PX4 through MAVSDK's native binding (``mavsdk`` ≥ 4), bridged to asyncio: the
vehicle (:mod:`.vehicle`) and its telemetry as the samples the service reads
(:mod:`.messages`). Imported only by ``mavdq fly --backend mavsdk``."""
