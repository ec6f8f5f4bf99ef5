"""Experience-bank retrieval cost: exact top-5 search and encoding throughput.

Top-5 query time of ``ExactCosineIndex`` at 1k, 10k and 100k stored experiences
of dimension 384 (random unit vectors, the shape of all-MiniLM-L6-v2
embeddings), the all-MiniLM-L6-v2 encoding throughput at batch 64 (skipped if
the ``embed`` extra is not installed), the hashing encoder's throughput, and
the cost of one crash-safe ``add`` to a bank on disk. Prints a table, then one
JSON line.

    python benchmarks/retrieval.py [--queries 300] [--sentences 1024]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from typing import Any

import numpy as np

from maconav.experience import (
    Encoder,
    ExactCosineIndex,
    ExperienceBank,
    HashingEncoder,
    SentenceTransformerEncoder,
)
from maconav.types import Experience

DIM = 384
SIZES = (1_000, 10_000, 100_000)


def unit_rows(rng: np.random.Generator, n: int) -> np.ndarray:
    vectors = rng.standard_normal((n, DIM)).astype(np.float32)
    return vectors / np.linalg.norm(vectors, axis=1, keepdims=True)


def query_ms(n: int, queries: int, rng: np.random.Generator) -> dict[str, float]:
    """Median and 95th-percentile milliseconds of one top-5 search over n rows."""
    index = ExactCosineIndex(DIM)
    index.add(unit_rows(rng, n))
    probes = unit_rows(rng, queries)
    index.search(probes[0], 5)  # warm-up
    times = []
    for probe in probes:
        started = time.perf_counter()
        index.search(probe, 5)
        times.append((time.perf_counter() - started) * 1e3)
    return {"median_ms": statistics.median(times),
            "p95_ms": statistics.quantiles(times, n=20)[-1]}


def sentences(n: int) -> list[str]:
    """Scene descriptions shaped like experience features F_k (10–20 words)."""
    colours = ["red", "green", "blue", "purple", "yellow", "grey"]
    things = ["ball", "box", "key", "door", "glass pane", "corridor"]
    return [f"subtask {i % 7}: go to the {colours[i % 6]} {things[(i // 6) % 6]}; "
            f"open directions front, left; {colours[(i + 2) % 6]} {things[(i + 3) % 6]} "
            f"ahead at {1 + i % 5}.0 m, a wall on the right" for i in range(n)]


def throughput(encoder: Encoder, texts: list[str], batch: int) -> float:
    """Sentences per second, encoding ``texts`` in batches of ``batch`` after a warm-up."""
    encoder.encode(texts[:batch])
    started = time.perf_counter()
    for start in range(0, len(texts), batch):
        encoder.encode(texts[start : start + batch])
    return len(texts) / (time.perf_counter() - started)


def add_ms(adds: int) -> float:
    """Median milliseconds of one fsync-committed ``add`` to a bank on disk."""
    with tempfile.TemporaryDirectory() as tmp, ExperienceBank.open(tmp) as bank:
        times = []
        for i, text in enumerate(sentences(adds)):
            experience = Experience(id=f"e{i}", features=text, f_err="door looks open",
                                    a_err="MoveForward", cause="transparent obstacle",
                                    a_corr="turn left")
            started = time.perf_counter()
            bank.add(experience)
            times.append((time.perf_counter() - started) * 1e3)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--queries", type=int, default=300, help="queries per bank size")
    parser.add_argument("--sentences", type=int, default=1024, help="sentences to encode")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)

    result: dict[str, Any] = {"dim": DIM, "k": 5, "queries": args.queries,
                              "cpus": os.cpu_count(), "search": {}}
    print(f"exact top-5 search, dim {DIM}, {args.queries} queries, {os.cpu_count()} CPUs")
    print(f"{'stored':>10} {'median ms':>10} {'p95 ms':>10}")
    for n in SIZES:
        row = query_ms(n, args.queries, rng)
        result["search"][str(n)] = row
        print(f"{n:>10} {row['median_ms']:>10.3f} {row['p95_ms']:>10.3f}")

    texts = sentences(args.sentences)
    result["hashing_sentences_per_s"] = throughput(HashingEncoder(), texts, 64)
    try:
        started = time.perf_counter()
        minilm = SentenceTransformerEncoder(batch_size=64)
        result["minilm_load_s"] = time.perf_counter() - started
        result["minilm_sentences_per_s"] = throughput(minilm, texts, 64)
    except ImportError as exc:
        print(f"all-MiniLM-L6-v2 skipped: {exc}")
        result["minilm_load_s"] = result["minilm_sentences_per_s"] = None
    result["persistent_add_median_ms"] = add_ms(200)

    print(f"\n{'encoder (batch 64)':<28} {'sentences/s':>12}")
    print(f"{'hashing-256':<28} {result['hashing_sentences_per_s']:>12.0f}")
    if result["minilm_sentences_per_s"] is not None:
        print(f"{'all-MiniLM-L6-v2':<28} {result['minilm_sentences_per_s']:>12.0f}"
              f"   (model load {result['minilm_load_s']:.1f} s)")
    print(f"\ncrash-safe add to a bank on disk (hashing-256): "
          f"{result['persistent_add_median_ms']:.2f} ms median")
    print(json.dumps(result))


if __name__ == "__main__":
    main()
