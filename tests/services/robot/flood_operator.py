"""A separate process that floods ``cmd/effectors``:
``python flood_operator.py ENDPOINT NAME RATE SECONDS POS QUAT [KEY]``.

KEY (default: the robot's ``cmd/effectors``) lets a test send the very same flood where nobody
listens, to measure what the flood costs the machine apart from what it costs the robot.
Sends RATE x SECONDS commands, at RATE at most; prints how many it sent.
"""

import json
import sys
import time

import numpy as np
import zenoh

from seiko.protocol import EffectorCommand, EffectorCommands, Keys, Kind, PoseMode, Sequencer
from seiko.services.session import zenoh_config

endpoint, name, rate, seconds = sys.argv[1], sys.argv[2], float(sys.argv[3]), float(sys.argv[4])
position, orientation = np.array(json.loads(sys.argv[5])), np.array(json.loads(sys.argv[6]))
session = zenoh.open(zenoh.Config.from_json5(json.dumps(zenoh_config(connect=(endpoint,)))))
key = sys.argv[7] if len(sys.argv) > 7 else Keys("robot").cmd_effectors
publisher = session.declare_publisher(key, express=True)
sequencer = Sequencer(name)
command = [EffectorCommand("left_hand", PoseMode.ABSOLUTE, False, position, orientation)]
time.sleep(0.5)
# RATE * SECONDS commands, at RATE or as fast as this machine sends them: the flood is the same
# size on a busy machine, only longer.
count = int(rate * seconds)
sent, start = 0, time.perf_counter()
while sent < count:
    elapsed = time.perf_counter() - start
    while sent < min(elapsed * rate, count):
        publisher.put(EffectorCommands(sequencer.header(Kind.EFFECTOR_COMMANDS), command).encode())
        sent += 1
    time.sleep(0.0005)
print(sent)
session.close()
