"""Writes the Spot API's FileDescriptorSet (the services socrates uses and everything they import)
from the bosdyn-api wheel, whose *_pb2 modules embed their serialized descriptors. Run by build.rs
when the `spot` feature is on; nothing it writes is committed (the protos are Boston Dynamics')."""
import importlib
import sys

SERVICES = [
    "auth_service", "directory_service", "time_sync_service", "lease_service", "estop_service",
    "power_service", "robot_command_service", "robot_state_service", "image_service",
]

try:
    from google.protobuf import descriptor_pb2, descriptor_pool
    for name in SERVICES:
        importlib.import_module("bosdyn.api." + name + "_pb2")
except ImportError as e:
    sys.stderr.write("missing: %s\n" % e)
    sys.exit(3)

pool = descriptor_pool.Default()
ordered = []
seen = set()


def visit(fd):
    if fd.name in seen:
        return
    seen.add(fd.name)
    for dep in fd.dependencies:
        visit(dep)
    ordered.append(fd)


for name in SERVICES:
    visit(pool.FindFileByName("bosdyn/api/%s.proto" % name))

out = descriptor_pb2.FileDescriptorSet()
for fd in ordered:
    proto = out.file.add()
    fd.CopyToProto(proto)
import bosdyn.api
version = getattr(bosdyn.api, "__version__", "")
sys.stdout.buffer.write(out.SerializeToString())
sys.stderr.write("bosdyn-api %s: %d files\n" % (version, len(ordered)))
