"""Link faults: a UDP relay between two MAVLink processes that loses, delays, duplicates, reorders and corrupts.

`model` decides what happens to each datagram (seeded, so a seed gives one fault pattern);
`engine` is the relay itself (two sockets, one thread, a heap of datagrams by due time);
`xdrone relay` is its command line and the scenario launcher puts one on every link of a
mission with a `[faults]` table.
"""
