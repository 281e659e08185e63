"""Training a bilateral policy, its folder, and the command (PyTorch: run in a pytest process of
its own, as the LeRobot export is; see scripts/test.sh)."""

import json
import pickle

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from retouch_console.backend.learn import training_set  # noqa: E402
from retouch_console.backend.learn.model import build_model  # noqa: E402
from retouch_console.backend.learn.policy_folder import (  # noqa: E402
    load_policy,
    load_runner,
    read_config,
    save_policy,
)
from retouch_console.backend.learn.training import TrainOptions, train  # noqa: E402
from retouch_console.backend.store import RecordingStore  # noqa: E402
from retouch_console.cli import main  # noqa: E402
from retouch_console.errors import RefusedError  # noqa: E402
from retouch_console.robot import load_robot  # noqa: E402
from retouch_console.tools.synthetic import synthetic_recording  # noqa: E402

SMALL = TrainOptions(epochs=4, seed=3, hidden=16, layers=1, window=20)


@pytest.fixture(scope="module")
def config():
    return load_robot()


@pytest.fixture(scope="module")
def data(config):
    takes = [synthetic_recording(1500, seed=k).with_meta(name=f"demo-{k}") for k in range(2)]
    return training_set(takes, config)


def test_the_loss_falls_and_a_seed_gives_the_same_weights(data):
    first = train(data, SMALL, noise=0.1)
    again = train(data, SMALL, noise=0.1)
    assert first.losses[-1] < first.losses[0]
    assert all(torch.equal(first.weights[k], again.weights[k]) for k in first.weights)
    other = train(data, TrainOptions(**{**SMALL.__dict__, "seed": 4}), noise=0.1)
    assert not all(torch.equal(first.weights[k], other.weights[k]) for k in first.weights)


def test_a_saved_policy_reloads_to_the_same_outputs_and_names_its_recordings(data, config, tmp_path):
    trained = train(data, SMALL, noise=0.1)
    folder = save_policy(tmp_path / "p", trained, data, config, SMALL, 0.1)
    spec = read_config(folder)
    assert [s["name"] for s in spec["lineage"]] == ["demo-0", "demo-1"] and spec["robot"] == config.name
    assert len(spec["channels"]["inputs"]) == 3 * config.n_joints and len(spec["training"]["losses"]) == 4
    policy = load_policy(folder, config)
    follower = data.sequences[0].inputs[:30]
    predicted, _ = policy.run(follower)
    model = build_model(trained.shape)
    model.load_state_dict(trained.weights)
    with torch.no_grad():
        x = torch.from_numpy(data.inputs.apply(follower).astype(np.float32))[None]
        expected = data.targets.invert(model(x)[0][0].numpy().astype(float))
        expected[:, : config.n_joints] += follower[:, : config.n_joints]  # a move from the follower
    assert predicted.shape == (30, 3 * config.n_joints) and np.allclose(predicted, expected, atol=1e-5)
    # step by step with the carried state: the same as the whole sequence at once
    state, steps = None, []
    for row in follower:
        y, state = policy.run(row[None], state)
        steps.append(y[0])
    assert np.allclose(np.array(steps), predicted, atol=1e-4)
    with pytest.raises(RefusedError, match="exists already"):
        save_policy(folder, trained, data, config, SMALL, 0.1)


class Payload:
    def __reduce__(self):
        import os

        return (os.system, (f"touch {MARKER}",))


MARKER = "/tmp/retouch-policy-payload-ran"


def test_a_policy_of_another_robot_or_with_code_in_its_weights_is_refused(data, config, tmp_path):
    import os

    trained = train(data, SMALL, noise=0.1)
    folder = save_policy(tmp_path / "p", trained, data, config, SMALL, 0.1)
    spec = json.loads((folder / "config.json").read_text())
    (folder / "config.json").write_text(json.dumps({**spec, "robot": "another_arm"}))
    with pytest.raises(RefusedError, match="robot 'another_arm'"):
        load_policy(folder, config)
    (folder / "config.json").write_text(json.dumps(spec))
    if os.path.exists(MARKER):
        os.remove(MARKER)
    with open(folder / "weights.npz", "wb") as file:  # a file someone hands you: a pickle inside
        np.savez(file, **{"head.bias": np.array([Payload()], dtype=object)})
    with pytest.raises(RefusedError, match="weights.npz: cannot be read"):
        load_policy(folder, config)
    assert not os.path.exists(MARKER)  # read without pickle: the payload never ran
    (folder / "weights.npz").write_bytes(pickle.dumps(Payload()))
    with pytest.raises(RefusedError, match="weights.npz: cannot be read"):
        load_policy(folder, config)
    assert not os.path.exists(MARKER)
    with pytest.raises(RefusedError, match="not a policy folder"):
        read_config(tmp_path)


def test_the_numpy_runner_gives_the_torch_network_s_outputs(data, config, tmp_path):
    trained = train(data, TrainOptions(**{**SMALL.__dict__, "layers": 2}), noise=0.1)
    folder = save_policy(tmp_path / "p", trained, data, config, SMALL, 0.1)
    policy, (runner, spec) = load_policy(folder, config), load_runner(folder, config)
    follower = data.sequences[1].inputs[:40]
    expected, _ = policy.run(follower)
    steps = np.array([runner.step(row) for row in follower])
    scale = data.targets.scale
    assert np.max(np.abs((steps - expected) / scale)) < 1e-4  # float32 torch vs float64 numpy
    assert np.allclose(spec["start"], data.start) and spec["duration"] == pytest.approx(3.0)


def test_the_train_command(tmp_path, capsys):
    store = RecordingStore(tmp_path)
    for k in range(2):
        store.save(synthetic_recording(1200, seed=k), f"demo-{k}")
    args = ["train", "demo-0", "demo-1", "--data-dir", str(tmp_path), "--epochs", "2", "--hidden", "8"]
    assert main([*args, "--layers", "1", "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"trained: saved '{tmp_path / 'policies' / 'demo-0-policy'}'")
    assert read_config(tmp_path / "policies" / "demo-0-policy")["training"]["epochs"] == 2
    assert main(["inspect", str(tmp_path / "policies" / "demo-0-policy")]) == 0
    shown = capsys.readouterr().out
    assert "trained on  2 recordings:" in shown and "  demo-1  recorded, 2.40 s" in shown
    assert main([*args, "--no-progress", "--out", str(tmp_path / "inside")]) == 2  # the store's folder
    assert main(["train", "no-such", "--data-dir", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "data folder" in err and "no recording named 'no-such'" in err


def test_the_gripper_s_channels_weigh_in_the_loss_as_asked():
    from retouch_console.backend.learn.training import channel_weights

    w = channel_weights(24, 7, 10.0)
    assert w.mean() == pytest.approx(1.0)
    assert w[[7, 15, 23]] == pytest.approx([w[7]] * 3) and w[7] / w[0] == pytest.approx(10.0)
    assert np.allclose(np.delete(w, [7, 15, 23]), w[0])
    assert np.allclose(channel_weights(24, None, 10.0), 1.0)


def test_the_warm_up_steps_read_the_start_at_rest_and_are_out_of_the_loss(data):
    from retouch_console.backend.learn.training import padded

    x0, y0, m0 = padded(data)
    x, y, m = padded(data, warmup=5)
    n = data.inputs.mean.shape[0] // 3
    assert x.shape[1] == x0.shape[1] + 5 and (m[:, :5] == 0).all() and np.array_equal(m[:, 5:], m0)
    assert np.array_equal(x[:, 5:], x0) and np.array_equal(y[:, 5:], y0)
    rest = data.inputs.invert(x[0, 0].astype(float))
    assert np.allclose(rest[:n], data.start[:n], atol=1e-5) and np.allclose(rest[n : 2 * n], 0.0, atol=1e-5)
    assert np.allclose(rest[2 * n :], data.start[2 * n :], atol=1e-5)
    assert (x[:, :5] == x[:1, :1]).all()  # every sequence, every warm-up step the same rest


@pytest.mark.parametrize("angle_drift", [0.0, 0.5])
def test_the_weighted_warm_started_angle_noised_training_is_seeded(data, config, angle_drift):
    extra = {"gripper": config.gripper_index, "gripper_weight": 5.0, "angle_noise": 0.003, "warmup": 3}
    extra.update(angle_drift=angle_drift, velocity_noise=0.5)
    first = train(data, SMALL, noise=0.1, **extra)
    again = train(data, SMALL, noise=0.1, **extra)
    assert all(torch.equal(first.weights[k], again.weights[k]) for k in first.weights)
    plain = train(data, SMALL, noise=0.1)
    assert first.losses != plain.losses


def test_a_drifting_angle_offset_wanders_slowly_at_its_spread():
    from retouch_console.backend.learn.training import drift

    off = drift(np.random.default_rng(0), (40, 2000, 3), 0.02, 50.0)
    assert off.shape == (40, 2000, 3) and off.dtype == np.float32
    assert off.std() == pytest.approx(0.02, rel=0.1)
    step = np.diff(off, axis=1).std()
    assert step < 0.2 * off.std()  # a step moves it little: an offset, not white noise
    lag = np.mean(off[:, 50:] * off[:, :-50]) / np.mean(off**2)
    assert lag == pytest.approx(np.exp(-1.0), abs=0.1)  # correlated over its time constant
    again = drift(np.random.default_rng(0), (40, 2000, 3), 0.02, 50.0)
    assert np.array_equal(off, again)
