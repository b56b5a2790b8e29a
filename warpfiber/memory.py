"""Memory a run needs, estimated before anything is allocated; a scene that would not fit is refused.

Per frozen element (device arrays, float64 positions):
- fibre bead: position and wrapped position (2 × 24 B), next-bead index (4), radius (8), body (4),
  hash-grid entry (~16: point id, cell key, sorted copies) = 80 B;
- dust sphere: position and column position (2 × 24), body (4), two hash grids (~32) = 84 B;
- fibre bead in flight (``solver.fibers_in_flight`` × beads per fibre): state and its copy after the
  chain term (4 × 24 B), topology and rest lengths (36), the implicit solve's factors (3 × 72 + 24),
  the mobile contact list (wrapped position 24, count 4, 16 initial entries × 4) ≈ 470 B, the frozen
  contact list (built-at position 24, count 4, 32 initial entries × 4) 156 B, and on a GPU the cyclic
  reduction's double buffers (2 × (3 × 288 + 48) B per bead pair ≈ 910 B per bead): 1,550 B counted on
  every device (the lists grow with the deposit's density: a bead's frozen list holds ~20–100 entries);
plus fixed costs: the hash grids' tables (128 × 128 × 64 cells × 8 B = 8 MB each), the top-surface
height map (cells of d/2, 4 B each), the dust bodies in flight (small), and the host
copies made for the result at the end (the arrays above once more, plus the HDF5 write buffers).

Per jet bead slot (up to ``jet.max_beads``, the capacity a jet may grow to): state, rheology and
landing records (132 B), lumped mass/charge/softening and the previous position (48), four RK4
stages and a zero stage (280) = 460 B on the device; the host mirror (140 B) and the trajectory
snapshots (~64 B per bead per snapshot, ~50 snapshots a flight). A process scene needs its jet's
and its mat's; the mat is estimated at ``fibers.diameter_um`` (the jet's diameter is not known
before the jet has run).
"""

from __future__ import annotations

import math

from .errors import BadInputError

BYTES_PER_BEAD = 80
BYTES_PER_MOBILE_BEAD = 1550
BYTES_PER_SPHERE = 84
GRID_TABLE = 128 * 128 * 64 * 8
BYTES_PER_JET_SLOT = 510  # per bead slot of a jet (jet.max_beads), measured from JetBatch's arrays (+40 B: the Coulomb sources)
HOST_BYTES_PER_JET_SLOT = 150 + 64 * 51  # (its host copies and the snapshots' share)
JET_SLOT_BENDING = 1160  # more with jet.viscous_bending: 3 block rows + the cyclic reduction's pair buffers
JET_SLOT_PROBE = (50, 50)  # (device, host) more with a probe plane (jet.probe_height_mm)


def jet_slot_bytes(bending: bool, probe: bool) -> tuple[int, int]:
    """(device, host) bytes per bead slot of a jet with these terms (tests/test_reliability.py measures them)."""
    dev = BYTES_PER_JET_SLOT + (JET_SLOT_BENDING if bending else 0) + (JET_SLOT_PROBE[0] if probe else 0)
    return dev, HOST_BYTES_PER_JET_SLOT + (JET_SLOT_PROBE[1] if probe else 0)


def heightmap_bytes(lx: float, ly: float, diameter: float) -> int:
    """Bytes of a deposit's top-surface height map: float32 cells of d/2 over lx × ly (m)."""
    return math.ceil(lx / (0.5 * diameter)) * math.ceil(ly / (0.5 * diameter)) * 4


def estimate_bytes(scene) -> tuple[int, int]:
    """(device bytes, host bytes) the run of ``scene`` needs: its kind's estimate (:mod:`warpfiber.kinds`)."""
    from .kinds import kind_of

    return kind_of(scene).estimate_bytes(scene)


def check_fits(scene, device: str):
    """BadInputError (exit 2) with the estimate if the run would not fit in the device's free memory
    (or, for the host copies, the machine's available memory)."""
    from .device import init_warp
    from .kinds import kind_of

    wp = init_warp()
    dev_bytes, host_bytes = estimate_bytes(scene)
    key = kind_of(scene).memory_key
    d = wp.get_device(device)
    free_dev = d.free_memory
    free_host = wp.get_device("cpu").free_memory
    need_host = host_bytes + (dev_bytes if d.is_cpu else 0)
    for need, free, where in ((dev_bytes, free_dev, str(device)), (need_host, free_host, "host")):
        if free and need > 0.9 * free:
            raise BadInputError(
                f"the run needs about {need / 2**30:.3g} GiB of {where} memory but {free / 2**30:.3g} GiB are "
                f"free (estimate: {BYTES_PER_BEAD} B per fibre bead, {BYTES_PER_SPHERE} B per dust sphere, plus the "
                f"grids and height map, {BYTES_PER_JET_SLOT} B per jet bead slot; docs/reliability.md); "
                + ("lower jet.max_beads" if key == "jet.max_beads" else "use a smaller domain or basis weight"),
                file=scene.source, key=key)
