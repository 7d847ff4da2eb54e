// How long one cache line takes to move between two cores of this machine: the unit cost of
// the halo traffic that bounds a multi-threaded step (bench's two-thread figures).
#pragma once

namespace regimemap::bench {

// One-way cache-line transfer time between the first two CPUs this process may run on, in ns:
// half the median round trip of a line bounced between two pinned threads. 0 when fewer than
// two CPUs are available.
double core_to_core_latency_ns();

}  // namespace regimemap::bench
