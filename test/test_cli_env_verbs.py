"""`--env` verbs (`disco data generate`, `disco train`): the env picks the lab function and the
defaults of the options left unset; `disco eval pusht` runs the committed policy end to end."""
import argparse
import json

from disco_cli import build_parser, main
from disco_cli.command import by_env

CALLS = []


def record(args):
    CALLS.append(vars(args).copy())
    return 7


def test_by_env_runs_the_envs_function_with_its_defaults_for_unset_options_only():
    run = by_env({"a": f"{__name__}:record"}, {"a": {"out": "data/a", "data": "x"}})
    CALLS.clear()
    assert run(argparse.Namespace(env="a", out=None, data="mine")) == 7
    assert CALLS == [{"env": "a", "out": "data/a", "data": "mine"}]


def test_the_pusht_defaults_are_not_the_grasp_defaults():
    parser = build_parser()
    for argv in (["train", "--env", "pusht"], ["data", "generate", "--env", "pusht"]):
        args = parser.parse_args(argv)
        assert args.out is None   # filled per env when the verb runs, not by argparse
    assert parser.parse_args(["train"]).env == "grasps"


def test_eval_pusht_runs_the_committed_policy(tmp_path, capsys):
    rc = main(["eval", "pusht", "--trials", "1", "--tasks", "top", "--methods", "disco", "--out", str(tmp_path),
               "--no-progress"])
    assert rc == 0
    result = json.loads((tmp_path / "pusht_eval.json").read_text())
    assert result["split"] == "validation" and set(result["rows"]) == {"top/disco"}
    assert (tmp_path / "pusht_rollouts.png").stat().st_size > 1000
    assert "unseen/disco" in capsys.readouterr().out   # top is an unseen detour
