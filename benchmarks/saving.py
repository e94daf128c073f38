"""The trained agents of a run, saved (``--save-agents``): one ``.npz`` per learner in
``<out>/agents/``, each read back by ``agents.base.Agent.load``."""

from __future__ import annotations

from pathlib import Path

from agents.base import Agent


def agent_files(run_id: str, learners: dict[str, Agent], main: Agent) -> dict[str, Agent]:
    """The file names of a run's trained agents: ``<run_id>.npz`` for the benchmarked agent,
    ``<run_id>__<car>.npz`` for each other learner (a learning opponent, an independent
    learner), named by the first car it drives."""
    files = {f"{run_id}.npz": main} if main.training != "none" else {}
    seen = {id(main)}
    for car, learner in learners.items():
        if id(learner) not in seen:
            seen.add(id(learner))
            files[f"{run_id}__{car}.npz"] = learner
    return files


def save_agents(folder: str | Path, files: dict[str, Agent]) -> list[str]:
    """Save each agent of ``files`` (name -> agent) in ``folder`` (atomic writes,
    ``Agent.save``); returns the names, sorted."""
    for name, learner in files.items():
        learner.save(Path(folder) / name)
    return sorted(files)
