"""Mission files: validation names the field and the file, and the CLI exits 2 without a traceback."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from xdrone.scenario.file import ScenarioError, load_scenario

GOOD = """
[mission]
name = "t"
task = "episodic"
model = "model.zip"
[world]
mailboxes = [[10.5, 12.5]]
[flight]
start = [3, 4]
[expect]
found_within_steps = 50
"""


@pytest.fixture
def folder(tmp_path):
    # Validation loads the model: a real one, as the pilot would fly it.
    shutil.copy(Path(__file__).resolve().parents[1] / "mission_files/models/episodic-history/model.zip",
                tmp_path / "model.zip")
    return tmp_path


def write(folder: Path, text: str) -> Path:
    p = folder / "m.toml"
    p.write_text(text)
    return p


def test_good_file_loads_with_defaults(folder):
    s = load_scenario(write(folder, GOOD))
    assert s.mission.task == "episodic" and s.model_path == folder / "model.zip"
    assert s.mailbox_list() == [(10.5, 12.5)] and s.start_cell() == (3, 4)
    assert s.flight.altitude == 5.0 and s.mission.speedup == "max"
    assert s.expect.found_within_steps == 50


@pytest.mark.parametrize("edit, message", [
    (GOOD.replace('name = "t"', 'name = "t"\ncolour = "red"'), "unknown key 'mission.colour'"),
    (GOOD + "\n[weather]\nrain = 1\n", "unknown table [weather]"),
    (GOOD.replace("start = [3, 4]", 'start = "middle"'), "flight.start"),
    (GOOD.replace("[world]", "[world]\nsize = \"big\""), "world.size must be a number"),
    (GOOD.replace('task = "episodic"', 'task = "continuous"'), "mission.task"),
    (GOOD.replace('model = "model.zip"', 'model = "missing.zip"'), "mission.model file"),
    (GOOD.replace('model = "model.zip"\n', ''), "mission.model is missing"),
    (GOOD.replace("[[10.5, 12.5]]", "[[10.5, 52.5]]"), "world.mailboxes[0]"),
    (GOOD.replace("found_within_steps = 50", "found_within_steps = 5.5"), "expect.found_within_steps must be an integer"),
    (GOOD.replace('task = "episodic"', 'task = "non-episodic"'), "run.steps"),
    (GOOD + "\n[wind]\nspeed = 50\n", "wind.speed"),
    ("[mission\nname=", "not valid TOML"),
])
def test_bad_files_name_the_field_and_the_file(folder, edit, message):
    path = write(folder, edit)
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    assert message in str(err.value)
    assert str(path) in str(err.value)


def test_cli_exit_code_2_and_one_line(folder):
    path = write(folder, GOOD.replace("[world]", "[world]\nsise = 40"))
    res = subprocess.run([sys.executable, "-m", "xdrone.cli", "mission", str(path)], capture_output=True, text=True,
                         timeout=60)
    assert res.returncode == 2
    assert res.stderr.strip().count("\n") == 0 and "world.sise" in res.stderr and str(path) in res.stderr
    res = subprocess.run([sys.executable, "-m", "xdrone.cli", "mission", str(folder / "nope.toml")],
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 2 and "does not exist" in res.stderr and "Traceback" not in res.stderr


def test_vehicle_params_file_is_resolved_and_checked(folder):
    (folder / "fence.parm").write_text("FENCE_E_MAX 25\n")
    s = load_scenario(write(folder, GOOD + '\n[vehicle]\nparams = "fence.parm"\n'))
    assert s.params_path == folder / "fence.parm"
    with pytest.raises(ScenarioError, match="vehicle.params file"):
        load_scenario(write(folder, GOOD + '\n[vehicle]\nparams = "nope.parm"\n'))


def test_a_mission_flies_a_noisy_range_sensor_unless_it_says_otherwise(folder):
    from xdrone.scenario.file import DEFAULT_RANGE_NOISE_M
    from xdrone.scenario.launcher import vehicle_args

    def vehicle_range_noise(text: str) -> str:
        args = vehicle_args(load_scenario(write(folder, text)), [])
        return args[args.index("--range-noise") + 1]

    assert DEFAULT_RANGE_NOISE_M == 0.3 and vehicle_range_noise(GOOD) == "0.3"
    assert vehicle_range_noise(GOOD + "\n[sensors]\ngps_noise = 1\n") == "0.3"  # a table without the key keeps it
    assert vehicle_range_noise(GOOD + "\n[sensors]\nrange_noise = 0\n") == "0"  # an exact sensor, when asked
    assert vehicle_range_noise(GOOD + "\n[sensors]\nrange_noise = 1.5\n") == "1.5"


FAULTS = GOOD + """
[faults]
loss = 20
latency = "100ms"
jitter = 20
duplicate = 1
gps_dropout = [10, 5.5]
[signing]
passphrase = "correct-horse"
"""


def test_faults_and_signing_tables_load(folder):
    from xdrone.scenario.launcher import pilot_args, vehicle_args

    s = load_scenario(write(folder, FAULTS))
    pilot, station, monitor = (s.link_faults(name) for name in ("pilot", "station", "monitor"))
    assert pilot.loss == pytest.approx(0.2) and pilot.latency_s == pytest.approx(0.1)
    assert pilot.jitter_s == pytest.approx(0.02) and pilot.duplicate == pytest.approx(0.01)
    assert len({pilot.seed, station.seed, monitor.seed}) == 3  # each link its own fault pattern
    assert s.gps_dropout == (10.0, 5.5)
    assert vehicle_args(s, [])[-2:] == ["--signing", "correct-horse"]
    assert pilot_args(s, "udpout:127.0.0.1:1", Path("f.json"))[-2:] == ["--signing", "correct-horse"]
    plain = load_scenario(write(folder, GOOD))
    assert plain.link_faults("pilot") is None and plain.gps_dropout is None and plain.passphrase is None
    assert "--signing" not in vehicle_args(plain, []) + pilot_args(plain, "udpout:127.0.0.1:1", Path("f.json"))


@pytest.mark.parametrize("edit, message", [
    (FAULTS.replace("loss = 20", "loss = 120"), "faults.loss must be a percentage in [0, 100]"),
    (FAULTS.replace("loss = 20", 'loss = "lots"'), "faults.loss must be a number"),
    (FAULTS.replace('latency = "100ms"', 'latency = "soon"'), "faults.latency must be milliseconds"),
    (FAULTS.replace("jitter = 20", "jitter = -5"), "faults.jitter must be milliseconds"),
    (FAULTS.replace("duplicate = 1", "duplicate = 1\nsnow = 3"), "unknown key 'faults.snow'"),
    (FAULTS.replace("[10, 5.5]", "[10]"), "faults.gps_dropout must be [after_s, duration_s]"),
    (FAULTS.replace("[10, 5.5]", "[10, 0]"), "faults.gps_dropout must have after_s >= 0 and duration_s > 0"),
    (FAULTS.replace("[10, 5.5]", '"soon"'), "faults.gps_dropout must be a list"),
    (FAULTS.replace('"correct-horse"', '""'), "signing.passphrase is missing or empty"),
    (FAULTS.replace('"correct-horse"', '"two words"'), "signing.passphrase is refused: the signing passphrase must not contain spaces"),
    (FAULTS.replace('"correct-horse"', '"caf\\u00e9"'), "signing.passphrase is refused: the signing passphrase must be printable ASCII"),
    (FAULTS.replace('passphrase = "correct-horse"', "key = 1"), "unknown key 'signing.key'"),
])
def test_bad_faults_and_signing_name_the_field(folder, edit, message):
    path = write(folder, edit)
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    assert message in str(err.value) and str(path) in str(err.value)


def test_a_random_mailbox_seed_is_drawn_per_load_and_recorded(tmp_path):
    from xdrone.scenario.file import load_scenario

    p = tmp_path / "m.toml"
    model = tmp_path / "model.zip"
    import shutil
    from pathlib import Path

    shutil.copy(Path(__file__).resolve().parents[1] / "mission_files/models/non-episodic-history/model.zip", model)
    p.write_text('[mission]\ntask = "non-episodic"\nmodel = "model.zip"\n[world]\nmailbox_seed = "random"\n'
                 '[run]\nsteps = 10\n')
    seeds = set()
    for _ in range(5):
        s = load_scenario(p)
        assert isinstance(s.world.mailbox_seed, int) and s.drawn == [f"world.mailbox_seed = {s.world.mailbox_seed}"]
        seeds.add(s.world.mailbox_seed)
    assert len(seeds) > 1  # five draws from a million are not all equal


@pytest.mark.parametrize("value", ['"sometimes"', "-3"])
def test_a_bad_mailbox_seed_names_the_field(tmp_path, value):
    from xdrone.scenario.file import ScenarioError, load_scenario

    import shutil
    from pathlib import Path

    shutil.copy(Path(__file__).resolve().parents[1] / "mission_files/models/episodic-history/model.zip",
                tmp_path / "model.zip")
    p = tmp_path / "m.toml"
    p.write_text(f'[mission]\nmodel = "model.zip"\n[world]\nmailbox_seed = {value}\n')
    with pytest.raises(ScenarioError, match="world.mailbox_seed"):
        load_scenario(p)
