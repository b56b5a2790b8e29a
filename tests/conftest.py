import pytest

from warpfiber.device import init_warp


@pytest.fixture(scope="session")
def wp():
    return init_warp()


def _cuda() -> bool:
    w = init_warp()
    return w.is_cuda_available() and w.get_cuda_device_count() > 0


# a test of a GPU path against the CPU's: skipped where no CUDA device is (CI), run on a GPU machine
needs_cuda = pytest.mark.skipif(not _cuda(), reason="needs a CUDA device")


# the smallest useful mat (40 µm, 2 g/m², ~13 fibres, about a second on one CPU core)
TINY_MAT = """
[scene]
kind = "mat"
seed = 5
[domain]
size_um = [40.0, 40.0]
[fibers]
diameter_um = 3.0
basis_weight_gsm = 2.0
spring_N_m_kg = 1e13
damping_N_s_m_kg = 1e8
"""

SMALL_MAT = """
[scene]
kind = "mat"
seed = 3
[domain]
size_um = [60.0, 60.0]
[fibers]
diameter_um = 3.0
basis_weight_gsm = 3.0
spring_N_m_kg = 1e13
damping_N_s_m_kg = 1e8
"""


@pytest.fixture
def small_mat_toml():
    return SMALL_MAT
