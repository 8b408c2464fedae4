"""The offline text embedder: an object its owner holds (no process-wide model), a bounded LRU cache,
a load that writes no environment and leaves torch's thread count alone, and a clear error for the
old use_embedder flag."""
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from disco_core.reasoning import language
from disco_core.reasoning.embedder import TextEmbedder
from disco_core.reasoning.offline import OfflineReasoner

ROOT = Path(__file__).resolve().parents[1]
EMB = TextEmbedder()


def needs_model():
    if not EMB.available():
        pytest.skip(f"text embedder unavailable: {EMB.failure()}")


def test_the_cache_keeps_the_most_recent_texts_up_to_its_size():
    needs_model()
    small = TextEmbedder(cache_size=2)
    E = small.embed(["lift the mug", "pour the water", "hammer a nail"])
    assert E.shape == (3, 384) and E.dtype == np.float32
    np.testing.assert_allclose(np.linalg.norm(E, axis=1), 1.0, atol=1e-5)
    assert small.cached_texts() == ["pour the water", "hammer a nail"]
    small.embed(["pour the water"])                    # a hit is the most recent again
    assert small.cached_texts() == ["hammer a nail", "pour the water"]
    again = small.embed(["lift the mug", "lift the mug"])   # evicted: embedded anew, same vector
    np.testing.assert_allclose(again, np.stack([E[0], E[0]]), atol=1e-5)
    assert small.cached_texts() == ["pour the water", "lift the mug"]
    assert TextEmbedder(cache_size=0).embed(["a cup"]).shape == (1, 384)
    assert small.embed([]).shape == (0, 384)


def test_nearest_ranks_labels_by_their_prototypes():
    needs_model()
    label, score, margin = EMB.nearest("tumbler", language.OBJECT_PROTOTYPES)
    assert label == "mug" and 0 < score <= 1 and margin > 0


@pytest.mark.parametrize("size", [-1, 1.5, "8", True])
def test_a_bad_cache_size_is_a_clear_error(size):
    with pytest.raises(ValueError, match="cache_size"):
        TextEmbedder(cache_size=size)


def test_disabled_by_the_operator_switch(monkeypatch):
    monkeypatch.setenv("DISCO_NO_EMBEDDER", "1")
    off = TextEmbedder()
    assert not off.available() and "DISCO_NO_EMBEDDER" in off.failure()
    with pytest.raises(RuntimeError, match="unavailable"):
        off.embed(["a mug"])
    assert language.parse("grasp the tumbler", off).unknown_object == "tumbler"   # the rules alone


def test_each_reasoner_owns_its_embedder_or_shares_the_one_it_is_given():
    a, b = OfflineReasoner(), OfflineReasoner()
    assert isinstance(a.embedder, TextEmbedder) and a.embedder is not b.embedder
    assert OfflineReasoner(use_embedder=False).embedder is None
    assert OfflineReasoner(embedder=EMB).embedder is EMB


def test_the_old_flag_is_a_clear_error():
    with pytest.raises(TypeError, match="embedder"):
        language.parse("grasp the mug", False)


PROBE = """
import os, sys
import torch
torch.set_num_threads(3)
from disco_core.reasoning import language
from disco_core.reasoning.offline import OfflineReasoner
r = OfflineReasoner()
assert "sentence_transformers" not in sys.modules, "loaded before first use"
p = language.parse("grasp the tumbler", r.embedder)
assert r.embedder.available(), r.embedder.failure()
assert p.family == "mug" and p.family_source == "embedding", p.summary()
assert torch.get_num_threads() == 3, torch.get_num_threads()
print("written:", sorted(k for k in ("HF_HUB_OFFLINE", "TRANSFORMERS_OFFLINE") if k in os.environ))
"""


def test_the_model_loads_lazily_from_the_package_without_environment_writes():
    needs_model()
    env = {k: v for k, v in os.environ.items() if k not in ("HF_HUB_OFFLINE", "TRANSFORMERS_OFFLINE")}
    out = subprocess.run([sys.executable, "-c", PROBE], cwd=ROOT, env=env, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "written: []" in out.stdout
