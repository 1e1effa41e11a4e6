"""The batch kernel's TSS and final-window RMS, bit for bit, pinned.

The values were computed by the kernel of commit d72fa5e (before the kernel was restructured for speed, issue 18)
and written here as float.hex strings. Every scenario the other tests cover is here: the ideal loop with the
controller on from t = 0, mid-run and at 20 s, delays of 1, 3 and 5 steps, a slave mismatch, measurement noise,
all combined, several conditions in one call, the final-RMS window, and a candidate that diverges (a non-finite
TSS). Each candidate appears 7 times in a population of 42, so that the values are checked in every position of
the vectorised loop over candidates and of the blocks split over the cores.
"""

import numpy as np
import pytest

from colpitts_core.batch import BatchEvaluator, ConditionsEvaluator
from colpitts_core.conditions import Conditions, with_mismatch
from colpitts_core.model import PAPER_PARAMS
from colpitts_core.scenario import Scenario

GAINS = np.array([[0.0, 2.4982], [0.25, 0.5], [0.6, 7.0], [0.79, 10.0], [0.05, 0.0], [0.0, 900.0]])
POPULATION = np.tile(GAINS, (7, 1))
MISMATCH = with_mismatch(PAPER_PARAMS, (0.05, -0.03, 0.02, 0.1, -0.04))
CONDITIONS = {
    "ideal": Conditions(),
    "delay 1": Conditions(delay_steps=1),
    "delay 5": Conditions(delay_steps=5),
    "mismatch": Conditions(slave_params=MISMATCH),
    "noise": Conditions(noise_std=0.02, noise_seed=11),
    "all": Conditions(delay_steps=3, slave_params=MISMATCH, noise_std=0.02, noise_seed=5),
}
WINDOW_STEPS = 200

# (enable_at, condition): (TSS of each of GAINS, RMS error over the last WINDOW_STEPS steps), dt = 2 ms, 2.5 s.
PINNED = {
    (0.0, "ideal"): (
        (
            "0x1.429bbc422f611p+5",
            "0x1.780d3442e67b1p+5",
            "0x1.48e47b973657bp+5",
            "0x1.4cd5229f2cc47p+5",
            "0x1.9fd3b18222afbp+5",
            "0x1.4f65c2073bad8p+5",
        ),
        (
            "0x1.244ad23609a52p+0",
            "0x1.181719ee802eap+1",
            "0x1.7f7c5cb021f48p+0",
            "0x1.9ba952f24117bp+0",
            "0x1.a43f42f1af8a3p+1",
            "0x1.c75b82f8e6bc2p+0",
        ),
    ),
    (0.0, "delay 1"): (
        (
            "0x1.44d9f570b5222p+5",
            "0x1.8311fa328c7fcp+5",
            "0x1.49020469c6bdcp+5",
            "0x1.4cc0867f84095p+5",
            "0x1.aeed4c6eb61b0p+5",
            "inf",
        ),
        (
            "0x1.1adfab6b47274p+0",
            "0x1.1f366c06e7b87p+1",
            "0x1.7b23d4fae8c59p+0",
            "0x1.9898a09490b70p+0",
            "0x1.afcdfc610a547p+1",
            "inf",
        ),
    ),
    (0.0, "delay 5"): (
        (
            "0x1.5292a70d0c91bp+5",
            "0x1.b8fdac9f198adp+5",
            "0x1.4b58f5504219bp+5",
            "0x1.4dc88cec3fb7ep+5",
            "0x1.f7622c3ed185ep+5",
            "0x1.01adb80be1639p+890",
        ),
        (
            "0x1.edecd518af466p-1",
            "0x1.3b8d4b4e9af1ep+1",
            "0x1.6a30ff80d27aap+0",
            "0x1.8c9317d2fcda7p+0",
            "0x1.dbc4822c348b0p+1",
            "0x1.9618ae93b4906p+445",
        ),
    ),
    (0.0, "mismatch"): (
        (
            "0x1.0e90a4ae56a08p+6",
            "0x1.67b3d0ca129eap+7",
            "0x1.50446af8a684dp+5",
            "0x1.50da5b75310f8p+5",
            "0x1.3ca93919bd404p+8",
            "0x1.69ebb64ff794cp+5",
        ),
        (
            "0x1.298acdd2cf224p+2",
            "0x1.629fd9cb75ef5p+3",
            "0x1.46d4f0bf32ee3p+0",
            "0x1.9bc48013d7727p+0",
            "0x1.08ca8b628bc47p+4",
            "0x1.1a7466c1c35a3p+1",
        ),
    ),
    (0.0, "noise"): (
        (
            "0x1.42b9c84b282e4p+5",
            "0x1.787fff641ddb1p+5",
            "0x1.48ed9de1b8be2p+5",
            "0x1.4cd53afd9c5bep+5",
            "0x1.9fc1445d87afcp+5",
            "0x1.4f78bbb854a61p+5",
        ),
        (
            "0x1.245ca86394b56p+0",
            "0x1.19766805560f7p+1",
            "0x1.7ee492bdd6c4ep+0",
            "0x1.9b0fb57d601b3p+0",
            "0x1.a4511b6b0d085p+1",
            "0x1.c74793896e810p+0",
        ),
    ),
    (0.0, "all"): (
        (
            "0x1.17ec1c84a0285p+6",
            "0x1.792f97aa12b66p+7",
            "0x1.535d9a8b4e4efp+5",
            "0x1.5210c7887e583p+5",
            "0x1.4579ed25a86b0p+8",
            "inf",
        ),
        (
            "0x1.27ab91ef297a6p+2",
            "0x1.6201173155b99p+3",
            "0x1.3b94bf46b08a4p+0",
            "0x1.93f6fe39892fdp+0",
            "0x1.07e38c357b24cp+4",
            "inf",
        ),
    ),
    (0.5, "ideal"): (
        (
            "0x1.a3af2b45866cdp+10",
            "0x1.c192d3dcd6d80p+11",
            "0x1.a6eeeb4cddfcap+9",
            "0x1.5c34c4569a33ap+9",
            "0x1.731d9d76dc883p+12",
            "0x1.53a52741a4fecp+8",
        ),
        (
            "0x1.38ae6702f3be8p+4",
            "0x1.ea22ed945531cp+4",
            "0x1.b15afb7f23ed8p+3",
            "0x1.927fe0a7dcc28p+3",
            "0x1.63ac9fb456e91p+5",
            "0x1.437f30e15ffdep+3",
        ),
    ),
    (0.5, "delay 1"): (
        (
            "0x1.a50565877e713p+10",
            "0x1.c23b0654e566ep+11",
            "0x1.a95b4686b7ea7p+9",
            "0x1.5e8a86b9dd4e7p+9",
            "0x1.732e10687244ap+12",
            "0x1.1cfbc69095715p+851",
        ),
        (
            "0x1.38bdce63ac1fap+4",
            "0x1.ea652ea8ea368p+4",
            "0x1.b14da6400a483p+3",
            "0x1.9273f55b93026p+3",
            "0x1.63b2dad642932p+5",
            "0x1.2dfc1103ec6a9p+426",
        ),
    ),
    (0.5, "delay 5"): (
        (
            "0x1.aa70c01dfe573p+10",
            "0x1.c4ddc7a4a6f8fp+11",
            "0x1.b3677dc9833bdp+9",
            "0x1.686280e0b43ddp+9",
            "0x1.736fc8e190836p+12",
            "0x1.91076d2b770e1p+719",
        ),
        (
            "0x1.38fb3ed64403bp+4",
            "0x1.eb7069a830b00p+4",
            "0x1.b116d25ca0f85p+3",
            "0x1.924354757900ap+3",
            "0x1.63cbd4115277ap+5",
            "0x1.663b139a8fc22p+360",
        ),
    ),
    (0.5, "mismatch"): (
        (
            "0x1.87983283aa796p+10",
            "0x1.9ab2ce879964bp+11",
            "0x1.92ffbf19a973fp+9",
            "0x1.4ebf76324e3c4p+9",
            "0x1.4e8975ffbb029p+12",
            "0x1.55afaf52fea80p+8",
        ),
        (
            "0x1.306438763e46ep+4",
            "0x1.d7bb2d98b2e10p+4",
            "0x1.ab078ddb82abap+3",
            "0x1.8e5fc0ed81988p+3",
            "0x1.50dfa4232fbc9p+5",
            "0x1.4582e52926f1bp+3",
        ),
    ),
    (0.5, "noise"): (
        (
            "0x1.a3c25db6a1e17p+10",
            "0x1.c1b4c78be1514p+11",
            "0x1.a6f3cee5f7d4dp+9",
            "0x1.5c35b0b0ff702p+9",
            "0x1.7340679fdc3d2p+12",
            "0x1.5396479daad03p+8",
        ),
        (
            "0x1.38b7e736dc2a0p+4",
            "0x1.ea37b0fba69b1p+4",
            "0x1.b162d7f4bca5bp+3",
            "0x1.92851c1ebaa06p+3",
            "0x1.63c0a6777e36ap+5",
            "0x1.437e1ba4e4c82p+3",
        ),
    ),
    (0.5, "all"): (
        (
            "0x1.8b7fa662485c3p+10",
            "0x1.9cdc93bb9e99bp+11",
            "0x1.99d7e960b7b19p+9",
            "0x1.55588cdc2ea86p+9",
            "0x1.4f0eab5c1f37bp+12",
            "0x1.6df1c32511245p+851",
        ),
        (
            "0x1.30a32d04277d8p+4",
            "0x1.d8b2c291b70c7p+4",
            "0x1.aaf1e27efa4d6p+3",
            "0x1.8e4a8cadbff11p+3",
            "0x1.5121cba6f40bcp+5",
            "0x1.5633b5b3cfa68p+426",
        ),
    ),
}

# The ideal loop, h = 1 ms, controller on at 20 s of 21 s.
AT_20_S = (
    "0x1.bfea0daeae09dp+6",
    "0x1.1c149ce451257p+7",
    "0x1.869c17c9de24fp+6",
    "0x1.7f2302827feb1p+6",
    "0x1.720b9d94e697ep+7",
    "0x1.66e5eda7f0f2dp+6",
)


def _expected(hexes: tuple[str, ...]) -> np.ndarray:
    return np.tile([float.fromhex(value) for value in hexes], 7)


@pytest.mark.parametrize("enable_at", [0.0, 0.5])
def test_kernel_gives_the_pinned_bits_under_each_condition_in_one_call(enable_at):
    scenarios = [Scenario(dt=2e-3, t_final=2.5, enable_at=enable_at, conditions=c) for c in CONDITIONS.values()]
    tss, rms = ConditionsEvaluator(scenarios).tss_and_final_rms(POPULATION, window_steps=WINDOW_STEPS)
    for c, name in enumerate(CONDITIONS):
        pinned_tss, pinned_rms = PINNED[(enable_at, name)]
        np.testing.assert_array_equal(tss[:, c], _expected(pinned_tss), err_msg=name)
        np.testing.assert_array_equal(rms[:, c], _expected(pinned_rms), err_msg=name)
        # One condition alone (its candidates split in blocks over the cores) gives the same bits.
        np.testing.assert_array_equal(BatchEvaluator(scenarios[c])(POPULATION), tss[:, c], err_msg=name)


def test_kernel_gives_the_pinned_bits_with_the_controller_on_at_20_s():
    tss = BatchEvaluator(Scenario(dt=1e-3, t_final=21.0, enable_at=20.0))(POPULATION)
    np.testing.assert_array_equal(tss, _expected(AT_20_S))
