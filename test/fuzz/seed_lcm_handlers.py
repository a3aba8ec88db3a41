"""Seeds for fuzz_lcm_handlers from a mission's LCM log: for every entry of the
harness's table (read from fuzz_lcm_handlers.c, so there is one copy of it),
a few real messages of the entry's type, each behind the entry's index byte
and a zero byte (the message carries its own fingerprint).

    .venv/bin/python test/fuzz/seed_lcm_handlers.py RUN/mission.lcmlog [OUT_DIR]
"""
import hashlib
import os
import re
import sys

import lcm

HERE = os.path.dirname(os.path.abspath(__file__))
PER_ENTRY = 4
MAX_BYTES = 70000


def entries():
    src = open(os.path.join(HERE, 'fuzz_lcm_handlers.c')).read()
    table = src[src.index('g_entries[] = {'):]
    table = table[:table.index('};')]
    return re.findall(r'\{P_(\w+), "(\w+)", __auv_(\w+)_get_hash\}', table)


def main():
    log_path = sys.argv[1]
    out = sys.argv[2] if len(sys.argv) > 2 else os.path.join(HERE, 'corpus', 'fuzz_lcm_handlers')
    os.makedirs(out, exist_ok=True)
    table = entries()
    # A message's type is known by its channel in the log; an entry takes messages of
    # its type from any channel of that type (SIM_FRAME_DOWN for SIM_FRAME_FRONT).
    type_of_channel = {ch: ty for _, ch, ty in table}
    type_of_channel.update({'SIM_FRAME_DOWN': 'frame_event_t', 'SIM_FRAME_FRONT': 'frame_event_t'})
    by_type = {}
    for ev in lcm.EventLog(log_path, 'r'):
        ty = type_of_channel.get(ev.channel)
        if ty and len(ev.data) <= MAX_BYTES:
            got = by_type.setdefault(ty, [])
            if len(got) < PER_ENTRY * 20:
                got.append(ev.data)
    written = 0
    for index, (proc, channel, ty) in enumerate(table):
        msgs = by_type.get(ty, [])
        step = max(1, len(msgs) // PER_ENTRY)
        for data in msgs[::step][:PER_ENTRY]:
            body = bytes([index, 0]) + data
            name = 'seed-%s-%s-%s' % (proc, channel, hashlib.sha1(body).hexdigest()[:10])
            with open(os.path.join(out, name), 'wb') as f:
                f.write(body)
            written += 1
    print('%d seeds in %s; no message of type %s in the log' % (
        written, out, ', '.join(sorted({ty for _, _, ty in table} - set(by_type))) or '(none missing)'))


if __name__ == '__main__':
    main()
