"""The vehicle's MAVLink endpoint: links, routing, telemetry streams and the protocols.

The endpoint makes our Vehicle look like an ArduCopter SITL to MAVProxy, MAVSDK and pymavlink.
It speaks MAVLink 2 through pymavlink's ardupilotmega dialect; one module per job:

- ``links``: pymavlink connection strings -> sockets (a ``udpin:`` link serves many peers)
- ``router``: forwards messages between links and peers, as ArduPilot's MAVLink routing does
- ``streams``: telemetry streams on simulation time, with a wall-clock rate cap
- ``commands``: COMMAND_LONG / COMMAND_INT / SET_MODE handling and COMMAND_ACK
- ``targets``: SET_POSITION_TARGET_LOCAL_NED / GLOBAL_INT
- ``missions``: the mission protocol state machine
- ``params``: the parameter protocol
- ``statustext``: ArduPilot-style chunking of long STATUSTEXT
- ``signing``: MAVLink 2 signing on every link (the key, SETUP_SIGNING, rejections counted by kind)
- ``endpoint``: ties all of the above to a Vehicle
"""
