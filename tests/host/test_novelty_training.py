"""The OOD detector's rows when the model is calibrated on its testbed and the
contact-spread run together (``train --data DS --data SPREAD --ood-spread SPREAD``):
every row's contact centre from its own run's ``loads.csv``, the spread's rows fitted
once, and the load and taxel ranges from the testbed's rows only."""

from __future__ import annotations

import numpy as np
from seaskin_host.dataset.store import TRIAL_STRIDE, Dataset, combine_datasets
from seaskin_host.training.ood import contacts_of, detector_rows

NAMES = tuple(f"T{i}" for i in range(7))


def run(tmp, name: str, loads: int, spread_mm: float, seed: int) -> Dataset:
    """A testbed-like dataset of ``loads`` loads, 4 rows each, and its loads.csv."""
    rng = np.random.default_rng(seed)
    folder = tmp / name
    folder.mkdir()
    c = rng.normal(0.0, spread_mm, (loads, 2))
    with open(folder / "loads.csv", "w", encoding="utf-8") as f:
        f.write("load,contact_x_mm,contact_y_mm\n")
        f.writelines(f"{k},{x:.4f},{y:.4f}\n" for k, (x, y) in enumerate(c))
    trial = np.repeat(np.arange(loads), 4)
    n = len(trial)
    return Dataset(rng.normal(0.0, 0.01, (n, 7)), rng.normal(0.0, 1.0, (n, 4)), trial,
                   np.arange(n) / 500.0, NAMES,
                   {"source": {"reference": str(folder / "reference.csv")}})


def test_a_combined_dataset_has_each_parts_contacts(tmp_path) -> None:
    own, spread = run(tmp_path, "tb", 30, 0.25, 1), run(tmp_path, "spread", 20, 1.0, 2)
    both = combine_datasets([own, spread])
    got = contacts_of(both)
    np.testing.assert_allclose(got[:len(own)], contacts_of(own))
    np.testing.assert_allclose(got[len(own):], contacts_of(spread))
    assert float(np.abs(got[len(own):]).mean()) > 2 * float(np.abs(got[:len(own)]).mean())


def test_a_spread_also_trained_on_is_fitted_once_and_sets_no_range(tmp_path) -> None:
    own, spread = run(tmp_path, "tb", 30, 0.25, 1), run(tmp_path, "spread", 20, 1.0, 2)
    both = combine_datasets([own, spread])
    split = {"seed": 7, "test_fraction": 0.2, "val_fraction": 0.1}
    v, _, _, c, tests, ranged = detector_rows([both], [spread], split)
    assert len(v) == len(both) and c is not None and tests == []
    assert (ranged == (both.trial < TRIAL_STRIDE)).all()  # the testbed's rows only
    # a spread not trained on is added (its train + validation trials), ids kept apart
    v2, _, tr2, _, tests2, ranged2 = detector_rows([own], [spread], split)
    assert len(v2) > len(own) and len(tests2) == 1 and ranged2.sum() == len(own)
    assert len(set(tr2[:len(own)].tolist()) & set(tr2[len(own):].tolist())) == 0


def test_evaluate_novelty_finds_the_cards_spread_among_its_datasets(tmp_path, capsys) -> None:
    """``evaluate --novelty`` on a model trained on a testbed and its contact-spread run
    (``--ood-spread``), given both as ``--data`` but no ``--spread``: the card names the
    spread run, so its held-out regrasps are scored as the spread, not counted as the
    testbed's false alarms."""
    import json
    from dataclasses import replace

    from seaskin_gateway.modelfiles import load_card
    from seaskin_host.cli import main
    from seaskin_host.dataset.store import load_dataset, save_dataset
    from seaskin_host.training.split import held_out_of

    skin = ("N1", "N2", "L", "R", "L'", "R'", "D")  # the default skin's taxels
    a, b = tmp_path / "a", tmp_path / "b"
    save_dataset(replace(run(tmp_path, "tb", 30, 0.25, 1), taxel_names=skin), a)
    save_dataset(replace(run(tmp_path, "spread", 20, 1.0, 2), taxel_names=skin), b)
    m = tmp_path / "m"
    assert main(["train", "--data", str(a), "--data", str(b), "--ood-spread", str(b),
                 "--out", str(m), "--epochs", "2", "--no-baselines", "--no-progress"]) == 0
    card = load_card(m)[1]
    capsys.readouterr()
    main(["evaluate", "--model", str(m), "--data", str(a), "--data", str(b), "--held-out",
          "--novelty", "--json", str(tmp_path / "n.json")])
    assert f"--data {b} is the card's contact-spread run" in capsys.readouterr().out
    rows = {r["novelty"]: r["rows"] for r in json.loads((tmp_path / "n.json").read_text())["rows"]}
    held = held_out_of(combine_datasets([load_dataset(a), load_dataset(b)]),
                       card.training["split"])
    of_b = int((held.trial // TRIAL_STRIDE == 1).sum())
    assert 0 < of_b < len(held)
    assert rows["held-out in-distribution (false alarms)"] == len(held) - of_b
    assert rows["contact spread, unseen loads (false alarms)"] == of_b
