"""Coverage-guided fuzzing of one reader with atheris (libFuzzer for Python: it keeps the inputs
that reach new lines of the readers' code and mutates those). Complements ``docs/fuzz.py``'s
blind mutations; the same rule: every input ends in a result or in a FileFormatError.

Run from the repository root, with atheris installed (``pip install atheris``):
``python docs/fuzz_atheris.py READER [libFuzzer flags, e.g. -runs=100000]``, READER one of the
names of ``docs/fuzz.py``'s targets (``"CARMEN log"``, ``"map yaml"``, ...). Prints the
executions, the project's errors by type and the findings (other exceptions and warnings, with
where they were raised); the inputs of the findings are written to ``/tmp/fuzz-findings``.
"""

from __future__ import annotations

import sys
import tempfile
import traceback
import warnings
from collections import Counter
from pathlib import Path

import atheris

sys.path.insert(0, str(Path(__file__).parent))
# Every reader's module must be first imported here to be instrumented: fuzz.py pulls in the
# readers (bags, amcl files, relations, sonar) that the package does not import itself.
with atheris.instrument_imports(include=["sensormodels"]):
    import fuzz

    import sensormodels as sm

# In memory where the system has it: every execution writes its input (slow on a busy disk).
FOLDER = Path(tempfile.mkdtemp(dir="/dev/shm" if Path("/dev/shm").is_dir() else None))
FINDINGS = Path("/tmp/fuzz-findings")
COUNTS: Counter = Counter()


def main() -> None:
    name, flags = sys.argv[1], sys.argv[2:]
    target = next(t for t in fuzz.targets(FOLDER) if t.name == name)
    corpus = FOLDER / "corpus"
    corpus.mkdir()
    (corpus / "seed").write_bytes(target.seed)
    path = FOLDER / f"input{target.suffix}"
    FINDINGS.mkdir(exist_ok=True)

    def one(data: bytes) -> None:
        path.write_bytes(data)
        COUNTS["executions"] += 1
        if COUNTS["executions"] % 20_000 == 0:
            # libFuzzer ends the process with exit(): the tally is printed as it goes.
            print(dict(COUNTS), flush=True)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("error")
                target.read(path)
            COUNTS["results"] += 1
        except (sm.FileFormatError, FileNotFoundError) as exc:
            COUNTS[type(exc).__name__] += 1
        except Exception as exc:  # the findings
            where = traceback.extract_tb(exc.__traceback__)[-1]
            key = f"{type(exc).__name__} at {Path(where.filename).name}:{where.lineno}"
            if COUNTS[key] == 0:
                (FINDINGS / f"{COUNTS['executions']}{target.suffix}").write_bytes(data)
                print(f"finding: {key}: {str(exc)[:160]}", flush=True)
            COUNTS[key] += 1

    atheris.Setup([sys.argv[0], *flags, str(corpus)], one)
    atheris.Fuzz()


if __name__ == "__main__":
    main()
