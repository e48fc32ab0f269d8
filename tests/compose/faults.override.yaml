# The compose fault suite's changes to compose.yaml: the robot starts in the living room facing
# away from the kitchen (missions of about half a minute, so the faults land mid-search), the
# simulated perception is exact (the suite is about the network, not about missed detections or
# misreads), missions give up after 7 minutes (room for a second pass over the map), and
# perception is not restarted by Docker (the suite starts it).
services:
  robot:
    command: ["robot", "--map", "maps/house", "--start", "12.0,3.0,0.0"]
  perception:
    command: ["perception", "--backend", "sim", "--sim-exact"]
    restart: "no"
  mission:
    command: ["mission", "--map", "maps/house", "--person", "mom", "--out", "/tmp/out", "--timeout-s", "420"]
