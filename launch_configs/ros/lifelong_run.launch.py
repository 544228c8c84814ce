"""Starts one lifelong run the way ROS 2 users start systems: `ros2 launch`.

    ros2 launch launch_configs/ros/lifelong_run.launch.py config:=jbw_colour_swap compress:=10 \
        algo:=ppo_icm seed:=1 out:=runs

The run's launcher (`lifelong run`) starts the five nodes (env, shift_scheduler, actor, learner,
curiosity) as processes of their own and supervises them: a node that fails ends the run with
its name, and Ctrl-C stops every node cleanly (files flushed, `run.json` says interrupted, and
`lifelong run --resume DIR` goes on from the last checkpoint). When the run ends, so does the
launch. Arguments left empty take the config's values; `extra` passes further flags through
(`extra:="--in-process --patience 120"`).
"""

import shlex

from launch import LaunchDescription
from launch.actions import (
    DeclareLaunchArgument,
    EmitEvent,
    ExecuteProcess,
    OpaqueFunction,
    RegisterEventHandler,
)
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration

# (launch argument, `lifelong run` flag, what it is)
FLAGS = [
    ("algo", "--algo", "algorithm preset instead of the config's (ppo, ppo_icm, dqn, ...)"),
    ("seed", "--seed", "seed (default: the config's first)"),
    ("steps", "--steps", "environment steps (default: the config's total_steps)"),
    ("out", "--out", "directory for run directories (default: the config's output_dir)"),
    ("ns", "--ns", "ROS namespace of the run's nodes (default: /<experiment>/seed<seed>)"),
    ("domain", "--domain", "ROS domain id (default: the config's, else ROS_DOMAIN_ID, else 0)"),
    ("fidelity", "--fidelity", "reference, corrected, or quirk names (docs/fidelity.md)"),
    ("compress", "--compress", "play the experiment N times faster"),
]


def run_action(context):
    value = lambda name: LaunchConfiguration(name).perform(context).strip()
    cmd = [value("lifelong"), "run", value("config")]
    for name, flag, _ in FLAGS:
        if value(name):
            cmd += [flag, value(name)]
    cmd += shlex.split(value("extra"))
    run = ExecuteProcess(cmd=cmd, name="lifelong_run", output="screen", sigterm_timeout="30")
    end = RegisterEventHandler(
        OnProcessExit(
            target_action=run,
            on_exit=[EmitEvent(event=Shutdown(reason="the lifelong run ended"))],
        )
    )
    return [run, end]


def generate_launch_description():
    args = [
        DeclareLaunchArgument(
            "config", description="experiment config file, or the name of an experiment preset"
        ),
        DeclareLaunchArgument(
            "lifelong",
            default_value="lifelong",
            description="the lifelong binary (a path, or a name on PATH)",
        ),
        DeclareLaunchArgument("extra", default_value="", description="further flags of lifelong run"),
    ]
    args += [DeclareLaunchArgument(n, default_value="", description=d) for n, _, d in FLAGS]
    return LaunchDescription(args + [OpaqueFunction(function=run_action)])
