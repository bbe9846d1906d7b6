"""The live virtual patient's motion and readings are final once made: an input fixes the
motion up to its time, later inputs never change it, and no reading lies past the newest
input (issue 15: a refitted spline turned the truth by rotations the gyroscope never saw)."""
import numpy as np

from tracking.sim.live_patient import LivePatientSource, chunk_samples, hermite_nodes


def test_the_piecewise_quintic_reproduces_a_quintic_and_is_held_outside():
    def f(t):
        return 1 + 2 * t - 3 * t**2 + 0.5 * t**3 - t**4 + 0.3 * t**5

    def df(t):
        return 2 - 6 * t + 1.5 * t**2 - 4 * t**3 + 1.5 * t**4

    def ddf(t):
        return -6 + 3 * t - 12 * t**2 + 6 * t**3

    nodes = np.array([0.0, 0.3, 0.5, 1.2])
    t = np.linspace(0.0, 1.2, 61)
    got = hermite_nodes(nodes, f(nodes)[:, None], df(nodes)[:, None], ddf(nodes)[:, None], t)
    np.testing.assert_allclose(got[:, 0], f(t), atol=1e-12)
    out = hermite_nodes(nodes, f(nodes)[:, None], df(nodes)[:, None], ddf(nodes)[:, None], np.array([-1.0, 2.0]))
    np.testing.assert_allclose(out[:, 0], [f(0.0), f(1.2)], atol=1e-12)


def test_later_inputs_never_change_the_motion_or_the_readings_already_made():
    src = LivePatientSource("S1", "rectangle", seed=1)
    made = []
    t = 0.0
    for k in range(120):  # 1.2 s of 10-ms game steps, the target jumping every 0.1 s
        t = round(t + 0.01, 10)
        target = src.path.point_at(np.floor(t * 10) / 10 / 2.0)
        src.push_input(t, target, 0.5 < t < 0.9)
        for chunk in src.take_chunks():
            assert chunk.t_last <= src.motion.t_input  # nothing past the newest input
            made.append((chunk, src.motion.evaluate(chunk.t_imu).upper_arm_rot))
    assert sum(len(c.t_imu) for c, _ in made) >= 110
    for chunk, rot in made:  # the truth the readings were made from is still the motion's
        kin = src.motion.evaluate(chunk.t_imu)
        np.testing.assert_array_equal(kin.upper_arm_rot, rot)
        np.testing.assert_array_equal(kin.shoulder, chunk.shoulder)
    t_imu = np.concatenate([c.t_imu for c, _ in made])
    np.testing.assert_allclose(t_imu, 0.01 * np.arange(1, len(t_imu) + 1))  # every IMU time once, in order
    # the readings trail the newest input by the shortest chunk and a step at most
    assert src.motion.t_input - max(c.t_last for c, _ in made) <= 0.04 + 1e-9
    assert all(s.t <= src.motion.t_input for c, _ in made for s in chunk_samples(c))
