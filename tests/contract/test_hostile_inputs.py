"""A table of hostile inputs driving every command through the CLI contract.

Each row is ``(command line, expected exit code, a fragment of the one stderr line)``.
For every row the harness asserts the exit code, exactly one stderr line, no traceback
or Python internals, and no file left behind (see ``conftest.py``). To add a case, add a
row: the fixtures folder (``conftest._build_fixtures``) holds the files named here.
"""

from __future__ import annotations

import pytest

from .conftest import assert_contract

PI = "--k1 5 --z 40"
PLANT = "--k0 2 --a 40"
MOTOR = "--R 1 --L 0.5 --Ke 0.01 --Kn 0.01 --J 0.01 --b 0.1"
VERIFY = "verify --model model.json --design d.json"

# Section 2: a user mistake in an output path is exit 2 and one line, before any work.
OUTPUT_PATHS = [
    (f"derive {MOTOR} -o adir", "is a folder"),
    (f"derive {MOTOR} -o afile/x.md", "afile is a file, not a folder"),
    ("derive -o /sys/x.md", "cannot write in /sys"),
    ("plan --a 40 -o adir", "is a folder"),
    ("plan --a 40 -o afile/t.csv", "afile is a file"),
    ("experiment step -o adir", "is a folder"),
    ("experiment step -o afile/x.csv", "afile is a file"),
    ("experiment sweep -o /sys/x.csv", "cannot write in /sys"),
    (f"run {PI} -o adir", "is a folder"),
    (f"run {PI} --device-loop -o afile/r.csv", "afile is a file"),
    (f"design {PLANT} -o adir", "is a folder"),
    (f"design {PLANT} -o afile/d.json", "afile is a file"),
    ("identify step step.csv -o adir", "is a folder"),
    ("identify step step.csv -o afile/m.json", "afile is a file"),
    (f"simulate {PLANT} {PI} -o adir", "is a folder"),
    (f"simulate {PLANT} {PI} -o afile/s.csv", "afile is a file"),
    ("init adir", "is a folder"),
    ("init afile/motorloop.toml", "afile is a file"),
    ("init /sys/motorloop.toml", "cannot write in /sys"),
    ("report p_ok.toml --out afile", "is a file, not a folder"),
    ("report p_ok.toml --out afile/r", "afile is a file"),
    ("demo --out afile", "is a file, not a folder"),
    ("demo --out /sys/out", "cannot write in /sys"),
    ("studio --no-browser --log-dir afile", "--log-dir afile: is a file"),
    ("fleet sim://lab-motor?count=10 -o adir", "name it *.parquet"),
    ("fleet missing.csv -o f.parquet", "no such file or folder"),
]

# Section 2: crashes on edge values, now refused at the flag with the range named.
EDGE_VALUES = [
    ("derive --R 1e308 --L 0.5 --Ke 0.01 --Kn 0.01 --J 0.01 --b 0.1", "--R: must be"),
    ("derive --R nan --L 0.5 --Ke 0.01 --Kn 0.01 --J 0.01 --b 0.1", "--R: must be"),
    ("derive --J 1e-308 --R 1 --L 0.5 --Ke 0.01 --Kn 0.01 --b 0.1", "--J: must be"),
    ("plan --a 1e308", "--a: must be"),
    ("plan --a 1e-308", "--a: must be"),
    ("plan --a inf", "--a: must be"),
    ("plan --a 40 --count 100000", "--count: must be an integer"),
    ("studio --no-browser --port 99999", "--port: must be an integer"),
    ("fleet sim://lab-motor?count=10 -o f.parquet --workers -1", "--workers: must be"),
    ("fleet sim://lab-motor?count=10 -o f.parquet --partition-size 0", "--partition-size: must"),
    ("fleet sim://lab-motor?count=-5 -o f.parquet", "out of range: count"),
    ("studio --no-browser --port -1", "--port: must be an integer"),
    (f"run {PI} --device-loop --stream-rate 0 -o r.csv", "--stream-rate: must be"),
    (f"run {PI} --device-loop --stream-rate 100000 -o r.csv", "--stream-rate: must be"),
    (f"run {PI} --device-loop --stream-rate -5 -o r.csv", "--stream-rate: must be"),
    (f"run {PI} --device-loop --stream-rate 5000 -o r.csv", "faster than the plant's tick"),
    ("report p_delays.toml", "delays_s must be a non-empty list"),
    ("report p_factors.toml", "sweep_k1_factors must be a non-empty list of numbers > 0"),
    (f"{VERIFY} --grid 100000", "--grid: must be an integer in [2, 1001]"),
    (f"{VERIFY} --grid 1", "--grid: must be an integer"),
    (f"{VERIFY} --examples -1", "--examples: must be"),
    (f"design {PLANT} --pm 179.9", "PM >= 180 deg cannot all hold"),  # safety: capped
    (f"design {PLANT} --pm 180", "--pm: must be a finite number in [0.01, 180) deg"),
    (f"design {PLANT} --gm nan", "--gm: must be"),
    (f"design {PLANT} --tolerated-delay 1e308", "--tolerated-delay: must be"),
    (f"margins {PLANT} {PI} --dead-time inf", "--dead-time: must be"),
    ('margins --num "1e308" --den "1 2"', "every coefficient must be a finite number"),
    ('margins --num "1" --den "0 0"', "leading coefficient must not be 0"),
]

# Section 3: bounded cost; inputs beyond the bound are refused with the bound named.
BOUNDED_COST = [
    (
        f"margins {PLANT} {PI} --dead-time 1e5",
        "--dead-time: must be a finite number in [0, 3600] s",
    ),
    ('margins --num 25 --den "1 1000" --dead-time 100', "phase crossovers"),
    (f"margins {PLANT} {PI} --dead-time 3000", "searches at most 50000"),
    (f"margins {PLANT} {PI} --dead-time 1e-310", "give 0 for no delay"),
    (f"simulate {PLANT} {PI} --duration 1e6", "more than 2e+06"),
    (f"simulate {PLANT} {PI} --duration 1e4 --sample-time 1e-7", "more than 2e+06"),
    ("experiment step --duration 86400 --sample-time 1e-6 -o x.csv", "more than 1e+07"),
]

# Section 4: wrong answers that used to be accepted.
WRONG_ANSWERS = [
    (f"run {PI} --period 1e-5 -o r.csv", "shorter than the plant's tick"),
    ("derive --dead-time -1", "--dead-time: must be a finite number in [0, 3600] s"),
    (f"run {PI} --duration -1 -o r.csv", "--duration: must be"),
    (f"run {PI} --duration nan -o r.csv", "--duration: must be"),
    (f"run {PI} --duration 0.001 -o r.csv", "shorter than two samples"),
    ("experiment step --sample-time 2 --duration 1 -o x.csv", "shorter than two samples"),
    ("experiment step --step-time 5 --duration 1 -o x.csv", "not inside the 1 s run"),
    ("experiment sweep --cycles 0 -o x.csv", "--cycles: must be an integer in [1, 10000]"),
    ("experiment sweep --cycles -3 -o x.csv", "--cycles: must be"),
    ("experiment sine --frequency 0 -o x.csv", "--frequency: must be"),
    ("experiment step --sample-time 0 -o x.csv", "--sample-time: must be"),
    ("emulator --duration -1", "--duration: must be"),
    ("emulator --duration nan", "--duration: must be"),
    ("emulator --watchdog-ms 0", "--watchdog-ms: must be an integer in [10, 5000] ms"),
    ("emulator --watchdog-ms 100000", "--watchdog-ms: must be"),
    (f"run --design d.json {PI} -o r.csv", "--design FILE or --k1 and --z, not both"),
    (f"simulate --bench --k0 1 --a 1 {PI}", "drop --k0 and --a"),
    (f"run {PI} --reference 40@ -o r.csv", "use R or R@T"),
    (f"run {PI} --reference 40@-1 -o r.csv", "T >= 0 s"),
    (f"run {PI} --reference nan -o r.csv", "must be finite"),
    ("design --model d.json", "holds a 'PIDesign'; --model needs a model file"),
    ("design --model banana.json", "holds a 'Banana'"),
    ("verify --model d.json --design d.json", "--model needs a model file"),
    ("verify --model model.json --design model.json", "give a design file"),
    (f"{VERIFY} --uncertainty unc_bad.json", "unknown key(s) ['foo']; expected an Uncertainty"),
    (f"{VERIFY} --uncertainty banana.json", "holds a 'Banana'"),
    ("report p_ftp.toml", "unknown scheme 'ftp'"),
    (f"simulate {PLANT} {PI} --saturation 0", "--saturation: must be"),
    (f"simulate {PLANT} {PI} --dead-time -1", "--dead-time: must be"),
    (f"design {PLANT} --safety 1", "--safety: must be"),
]

# Section 5: messages in the user's terms.
MESSAGES = [
    ("derive --params motor_extra.toml", "unknown key(s) foo for MotorParameters; valid keys"),
    ("derive --params motor_missing.toml", "MotorParameters is missing Kn, J, b; add them"),
    ("identify step step.csv --amplitude nan", "--amplitude: must be a finite number"),
    (f"{VERIFY} --uncertainty ci99", "give ci95 (the model's intervals), none, or a"),
    ("identify step missing.csv", "missing.csv"),
    ("identify step empty.csv", "empty.csv"),
    ("identify step binary.csv", "binary.csv"),
    ("design --model text.json", "text.json"),
    ("report missing.toml", "motorloop init"),
    ("derive --params nowhere.toml", "no such file"),
    ("derive --params banana.json", "holds a 'Banana', not a MotorParameters"),
    ("plan --model banana.json", "holds a 'Banana'; --model needs a model file"),
    ("plan --model d.json", "holds a 'PIDesign'"),
    ("experiment step --plant ftp://x -o x.csv", "unknown scheme 'ftp'"),
    ("identify freq step.csv --freq-unit Hz -o adir", "is a folder"),
    ("design --plants nowhere.csv", "no such plants CSV; check the path"),
    ("design --plants binary.csv", "cannot read the plants CSV"),
    ("design --plants plants_nan.csv", "plants_nan.csv:3: k0 must be finite"),
    ("simulate --k1 5 --z 40", "give the plant: --k0 and --a, --model and --design, or --bench"),
    ("margins --k0 2 --a 40", "give --num and --den, or all of"),
    ("run -o r.csv", "give --design design.json"),
    ("init afile", "already exists; pass --force"),
    ("studio --no-browser --plant sim://lab-motor?limit=-5", "use > 0 V"),
]

TABLE = [
    pytest.param(argv, fragment, id=f"{section}: {argv}")
    for section, rows in (
        ("outputs", OUTPUT_PATHS),
        ("edges", EDGE_VALUES),
        ("cost", BOUNDED_COST),
        ("wrong", WRONG_ANSWERS),
        ("messages", MESSAGES),
    )
    for argv, fragment in rows
]


@pytest.mark.parametrize(("argv", "fragment"), TABLE)
def test_hostile_input_is_one_line_exit_2_and_leaves_nothing(cli, argv, fragment):
    outcome = cli(argv)
    assert outcome.code == 2, f"exit {outcome.code}: {outcome.err}"
    assert_contract(outcome)
    assert fragment in outcome.err, outcome.err


def test_the_table_is_large_and_covers_every_command():
    from motorloop.cli import COMMANDS

    commands = {p.values[0].split()[0] for p in TABLE}
    assert commands == set(COMMANDS), set(COMMANDS) - commands
    assert len(TABLE) >= 90
