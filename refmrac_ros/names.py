"""Names of the run's topics and of their channels (ROS-free: the layout and the params use them without rclpy).

Every sample is a ``sensor_msgs/msg/JointState`` whose ``header.stamp`` is
the sample's time, ``name`` holds the channel names and ``position`` their
values (SI units, radians); see docs/interface.md.
"""

from __future__ import annotations

START_TOPIC = "/refmrac/start"
#: --keep-going: the orchestrator names the formation members whose nodes died (std_msgs/String, latched).
LOST_TOPIC = "/refmrac/lost"
CLOCK_TOPIC = "/clock"
DIAGNOSTICS_TOPIC = "/diagnostics"


def join(ns: str, name: str) -> str:
    """``/leader`` + ``y_m`` -> ``/leader/y_m``."""
    return f"{ns.rstrip('/')}/{name}" if ns not in ("", "/") else f"/{name}"


def sample_topics(leader_ns="/leader", follower_ns="/follower", controller_ns="/controller") -> dict[str, str]:
    """Topic name of every signal."""
    return {
        "leader": join(leader_ns, "signals"),        # [y_m, u_m, x_m.0 .. x_m.(n_m-1), y_m0.0 ..]
        "follower": join(follower_ns, "signals"),    # [y, y_0.0 .., x.0 .. x.(n-1)] (y_0, x when used)
        "truth": join(follower_ns, "truth"),         # [y, d]: true output and input disturbance (only with either)
        "leader_truth": join(leader_ns, "truth"),    # [y_m]: true leader output (only with noise on y_m)
        "u": join(controller_ns, "u"),               # [u]
        "diagnostics": join(controller_ns, "diagnostics"),
    }


def leader_channels(n_m: int, n_m0: int = 0) -> list[str]:
    """Channels of ``<leader_ns>/signals``: ``y_m, u_m, x_m.0 .. x_m.(n_m-1)``, then ``y_m0.0 ..`` (``ps_ym0``)."""
    return ["y_m", "u_m"] + [f"x_m.{i}" for i in range(n_m)] + [f"y_m0.{i}" for i in range(n_m0)]


#: Channels of the follower's ground-truth topic (published only with noise or a disturbance).
TRUTH_CHANNELS = ["y", "d"]


def follower_channels(n: int, with_state: bool, n_0: int = 0) -> list[str]:
    """Channels of ``<follower_ns>/signals``: ``y``, its partial state ``y_0.0 .. y_0.(n_0-1)`` (partial-state
    schemes), and ``x.0 .. x.(n-1)`` when it publishes its state.
    """
    return ["y"] + [f"y_0.{i}" for i in range(n_0)] + ([f"x.{i}" for i in range(n)] if with_state else [])


def u_channels(u_hold: str = "zoh") -> list[str]:
    """Channels of ``<follower_ns>/u``: ``u``, and with the ramp hold ``u_slope``, the slope (units of ``u`` per s)
    over the period: the follower applies ``u + u_slope (t - t_k)`` (docs/sampled_design.md, "The ramp hold").
    """
    return ["u", "u_slope"] if u_hold == "ramp" else ["u"]
