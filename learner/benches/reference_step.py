"""A NumPy reference of the learner's decide+learn step at the paper's size, for timing.

The same step as `cargo bench -p learner --bench step` (one `PaperLearner::step` with the
default hyper-parameters), written the way an RL researcher would write it in NumPy: full
normalized Gaussian RBF grids (eq. 18-21), Q(s, a) = phi_s^T W phi_a over the 36 x 54 weight
matrix (eq. 17, 20), SARSA(lambda) with accumulating traces, the hybrid policy (Gibbs for the
binary action, eq. 23; Gaussians with RBF means for the continuous ones, eq. 24), V(s) from the
three-point Gauss-Hermite expectation of the action features (eq. 15), and the policy-gradient
actor step with the TD-error advantage (eq. 12-16). float32 throughout, as in the Rust learner.
It is a timing reference, not a bit-exact twin: the Rust learner tabulates the per-dimension
RBF factors, scales its traces and draws its own random numbers.

Run (from the repository root):
    python3 -m venv target/venv-ref && target/venv-ref/bin/pip install numpy   # target/ is ignored by git
    target/venv-ref/bin/python learner/benches/reference_step.py
It prints the median time of one step (wall and thread CPU) over batches of steps, on the
bench's cycle of 64 observations, after 10 000 warm-up steps.
"""

import itertools
import math
import time

import numpy as np

F = np.float32
GAMMA, LAMBDA, ALPHA, SIGMA = F(0.9), F(0.9), F(0.1), F(0.2)
STATE_RANGES = [(0.0, 100.0), (0.0, 100.0)]  # two mini hopper levels, %
ACTION_RANGES = [(0.5, 5.0), (0.5, 5.0), (0.0, 1.0)]  # priming times (s), belt speed
NC = 3  # centers per continuous dimension
BETA_C = F(1.0 / (2.0 * (1.0 / (NC - 1)) ** 2))  # width = one center spacing
BETA_B = F(1.0 / (2.0 * 0.5**2))  # binary width 1/2
CONT = np.linspace(0.0, 1.0, NC, dtype=F)
BIN = np.array([0.0, 1.0], dtype=F)

# State grid: 2 binary then 2 continuous dimensions (36 points); action grid: 3 continuous
# then 1 binary (54 points); the last dimension varies fastest.
STATE_CENTERS = np.array(list(itertools.product(BIN, BIN, CONT, CONT)), dtype=F)
STATE_BETA = np.array([BETA_B, BETA_B, BETA_C, BETA_C], dtype=F)
ACTION_CENTERS = np.array(list(itertools.product(CONT, CONT, CONT, BIN)), dtype=F)
ACTION_BETA = np.array([BETA_C, BETA_C, BETA_C, BETA_B], dtype=F)
GH_NODES = np.array([0.0, -math.sqrt(3.0), math.sqrt(3.0)], dtype=F)
GH_WEIGHTS = np.array([2.0 / 3.0, 1.0 / 6.0, 1.0 / 6.0], dtype=F)


def rbf(x, centers, beta):
    """Normalized Gaussian RBF features of x over a grid of centers (eq. 19, 21)."""
    a = np.exp(-(((x - centers) ** 2) * beta).sum(axis=1))
    return a / a.sum()


def norm(x, ranges):
    lo = np.array([r[0] for r in ranges], dtype=F)
    hi = np.array([r[1] for r in ranges], dtype=F)
    return np.clip((np.asarray(x, dtype=F) - lo) / (hi - lo), 0.0, 1.0)


def expected_action_features(mu, p_true):
    """E_pi[phi_a] = outer product of per-dimension expectations (eq. 15)."""
    per_dim = []
    for m in mu:
        nodes = np.clip(m + SIGMA * GH_NODES, 0.0, 1.0)[:, None]  # (3, 1)
        g = np.exp(-BETA_C * (nodes - CONT) ** 2)
        per_dim.append(GH_WEIGHTS @ (g / g.sum(axis=1, keepdims=True)))
    gb = np.exp(-BETA_B * (BIN[:, None] - BIN) ** 2)
    gb = gb / gb.sum(axis=1, keepdims=True)  # row k: factors at value k
    per_dim.append((1.0 - p_true) * gb[0] + p_true * gb[1])
    out = per_dim[0]
    for f in per_dim[1:]:
        out = np.outer(out, f).ravel()
    return out.astype(F)


class Learner:
    def __init__(self, seed):
        self.rng = np.random.default_rng(seed)
        self.w = np.zeros((36, 54), dtype=F)
        self.e = np.zeros((36, 54), dtype=F)
        self.theta_c = np.full((3, 36), 0.5, dtype=F)
        self.theta_d = np.zeros((2, 36), dtype=F)
        self.pending = None

    def step(self, obs_binary, obs_cont, reward, applied_cont, applied_bin):
        # 1. features and policy at s'
        s = np.concatenate([np.asarray(obs_binary, dtype=F), norm(obs_cont, STATE_RANGES)])
        ps = rbf(s, STATE_CENTERS, STATE_BETA)
        mu = self.theta_c @ ps
        h = self.theta_d @ ps
        p_true = F(1.0 / (1.0 + np.exp(-(h[1] - h[0]))))
        # 2. draw a'
        u = np.clip(mu + SIGMA * self.rng.standard_normal(3).astype(F), 0.0, 1.0)
        b = bool(self.rng.random() < p_true)
        pa = rbf(np.append(u, F(b)), ACTION_CENTERS, ACTION_BETA)
        mean_pa = expected_action_features(mu, p_true)
        lo = np.array([r[0] for r in ACTION_RANGES], dtype=F)
        hi = np.array([r[1] for r in ACTION_RANGES], dtype=F)
        action = lo + (hi - lo) * u
        # 3.-4. SARSA(lambda) and the actor on the pending (s, a_applied)
        if self.pending is not None:
            ps0, mu0, p0, mean0 = self.pending
            ua = norm(applied_cont, ACTION_RANGES)
            pa0 = rbf(np.append(ua, F(applied_bin)), ACTION_CENTERS, ACTION_BETA)
            q_prev = ps0 @ self.w @ pa0
            v_prev = ps0 @ self.w @ mean0
            u_next = ps @ self.w
            q_next, v_next = u_next @ pa, u_next @ mean_pa
            delta = reward + GAMMA * q_next - q_prev
            adv = reward + GAMMA * v_next - v_prev
            self.e = GAMMA * LAMBDA * self.e + np.outer(ps0, pa0)
            self.w += ALPHA * delta * self.e
            # policy gradient; the Gaussian score times sigma^2 (natural gradient of the mean)
            self.theta_c += np.outer(ALPHA * adv * (ua - mu0), ps0)
            y = F(applied_bin)
            self.theta_d += np.outer(ALPHA * adv * np.array([p0 - y, y - p0], dtype=F), ps0)
        # 5. (s', a') becomes the pending pair
        self.pending = (ps, mu, p_true, mean_pa)
        return action, b


def main():
    inputs = []
    for k in range(64):
        x = float(k)
        inputs.append(
            (
                [k % 3 == 0, k % 5 == 0],
                [(x * 7.3) % 100.0, (x * 13.1 + 20.0) % 100.0],
                F(math.sin(x * 0.37)),
            )
        )
    learner = Learner(1)
    applied = (np.ones(3, dtype=F), False)
    k = 0
    for _ in range(10_000):
        ob, oc, r = inputs[k % 64]
        k += 1
        applied = learner.step(ob, oc, r, *applied)
    wall, cpu = [], []
    batch = 500
    for _ in range(40):
        t0, c0 = time.perf_counter(), time.thread_time()
        for _ in range(batch):
            ob, oc, r = inputs[k % 64]
            k += 1
            applied = learner.step(ob, oc, r, *applied)
        c1, t1 = time.thread_time(), time.perf_counter()
        wall.append((t1 - t0) / batch)
        cpu.append((c1 - c0) / batch)
    wall.sort()
    cpu.sort()
    print(
        f"numpy {np.__version__} reference step: "
        f"{wall[len(wall) // 2] * 1e6:.1f} us wall median, "
        f"{cpu[len(cpu) // 2] * 1e6:.1f} us thread-CPU median"
    )


if __name__ == "__main__":
    main()
