"""One error taxonomy: every error names its field, keeps its class when re-labelled and survives pickling."""

import importlib
import inspect
import pickle
import pkgutil

import pytest

import refmrac_ros
from refmrac_ros.config import load_scenario
from refmrac_ros.errors import AssumptionError, ConfigError, DimensionError, RefmracError
from refmrac_ros.params import build_controller, params_for

ROS_MODULES = ("refmrac_ros.nodes", "refmrac_ros.ros", "refmrac_ros.testing", "refmrac_ros.cli.replay",
               "refmrac_ros.bench")


def package_errors():
    """Every exception class defined in a ROS-free module of the package."""
    found = {}
    for mod in pkgutil.walk_packages(refmrac_ros.__path__, "refmrac_ros."):
        if mod.name.startswith(ROS_MODULES):
            continue
        m = importlib.import_module(mod.name)
        for _, cls in inspect.getmembers(m, inspect.isclass):
            if issubclass(cls, Exception) and cls.__module__ == mod.name:
                found[cls.__qualname__] = cls
    return found


def test_every_error_of_the_package_is_a_refmrac_error_with_a_field():
    errors = package_errors()
    assert {"ConfigError", "AssumptionError", "DimensionError", "LogError", "RunError"} <= set(errors)
    for name, cls in errors.items():
        assert issubclass(cls, RefmracError), name
        exc = cls("where", "what is wrong") if issubclass(cls, (ConfigError, AssumptionError, DimensionError)) \
            else cls("what is wrong")
        assert hasattr(exc, "field") and exc.reason == "what is wrong", name


@pytest.mark.parametrize("cls", [ConfigError, AssumptionError, DimensionError])
def test_relabelling_keeps_the_class_and_pickling_keeps_everything(cls):
    exc = cls("Gamma", "must be symmetric")
    moved = exc.at("controller.Gamma")
    assert type(moved) is cls and moved.field == "controller.Gamma" and moved.reason == exc.reason
    assert str(moved) == "controller.Gamma: must be symmetric"
    back = pickle.loads(pickle.dumps(moved))       # e.g. from a process-pool worker
    assert type(back) is cls and (back.field, back.reason, str(back)) == (moved.field, moved.reason, str(moved))


def test_the_taxonomy_separates_arguments_sizes_and_assumptions():
    # Dimension errors are not assumption errors (they were once a subclass).
    assert not issubclass(DimensionError, AssumptionError) and not issubclass(ConfigError, AssumptionError)


@pytest.fixture(scope="module")
def controller_params():
    return params_for(load_scenario("config/fig2.yaml"), nodes=("controller",))["controller"]["ros__parameters"]


@pytest.mark.parametrize("key, value, kind, field, reason", [
    ("rho0", 1.0, ConfigError, "rho0", "sign of k_p"),
    ("sign_kp", 2, ConfigError, "sign_kp", "-1 or +1"),
    ("gamma", 0.0, ConfigError, "gamma", "positive"),
    ("hold", "cubic", ConfigError, "hold", "must be one of"),
    ("design", "discrete", ConfigError, "design", "must be one of"),
    ("u_hold", "foh", ConfigError, "u_hold", "must be one of"),
    ("u_hold", "ramp", ConfigError, "u_hold", "needs design: sampled"),
    ("scheme", "pid", ConfigError, "scheme", "must be one of"),
    ("theta0", [1.0, 2.0], DimensionError, "theta0", "n_theta"),
    ("Lambda", [1.0, -1.0, 1.0, 1.0], ConfigError, "Lambda", "stable"),
    ("rate", 0.0, ConfigError, "rate", "positive"),
])
def test_node_parameters_are_checked_by_the_core_and_named_as_parameters(controller_params, key, value, kind,
                                                                        field, reason):
    """The controller node's parameters reach the core's one check, and its error names the parameter."""
    p = dict(controller_params, **{key: value})
    with pytest.raises(RefmracError) as exc:
        build_controller(p)
    assert type(exc.value) is kind and exc.value.field == field and reason in exc.value.reason, repr(exc.value)
