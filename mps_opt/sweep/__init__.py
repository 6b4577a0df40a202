"""Parameter-sweep driver: content-addressed resumable run store, pluggable executors and the
sweep loop that runs only the design runs whose records are missing; ``predict(run_dir, **inputs)``
evaluates a finished study's saved response surfaces (mps_opt.analysis.predict)."""

from typing import Any

__all__ = ["predict"]


def __getattr__(name: str) -> Any:
    # lazy: `import mps_opt.sweep` (the CLI) must not import sklearn before it has checked its input
    if name == "predict":
        from mps_opt.analysis.predict import predict

        return predict
    raise AttributeError(f"module 'mps_opt.sweep' has no attribute {name!r}")
