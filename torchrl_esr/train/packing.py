"""A grid point's seeds in one process: k ordinary runs stepped in lockstep, their ESR updates fused on CUDA.

``seeds=[0,1,2,3,4]`` runs each seed's run exactly as a separate run would (its own folder, data
buffers, envs, evaluations, checkpoints and resume), each in its own thread. The threads never run at
the same time: :class:`Lockstep` hands one turn around, and installs the turn's seed's random
generators (torch's, NumPy's and Python's) while it runs, so seed s draws exactly the numbers a separate
run of seed s draws, in the same order. A run that reaches an update draws its action noise, hands the
update to the pack and waits; once every running seed waits, the pack makes their updates and wakes them.
On CUDA (:func:`fuses_updates`) the updates of ESR learners in the same phase are one call
(:func:`fused_update`): each seed's loss terms ``vmap``-ped over the seeds' stacked parameters, the seeds'
totals summed and back-propagated once (they share no parameter, so each seed's gradients are exactly its
own), then one Adam step over all seeds' parameters and each seed's targets. Any other update (on a CPU,
another method, a variant whose loss draws its own random numbers) is made as the separate run makes it.
``docs/speed.md``, "Seeds in one process".
"""

from __future__ import annotations

import functools
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase

from torchrl_esr.runs.sealed import PortableRNGState
from torchrl_esr.train.stop import StopRequest

__all__ = [
    "Lockstep",
    "PackMember",
    "PackStop",
    "SeedStopped",
    "UpdateRequest",
    "fused_update",
    "fuses_updates",
    "make_updates",
    "one_adam_step",
]


@dataclass
class UpdateRequest:
    """One seed's update, handed to the pack: the batch and the action noise the seed drew for it."""

    agent: Any  # an ESRAgent
    batch: TensorDictBase
    noise: torch.Tensor | None
    diagnostics: bool

    def group(self) -> tuple:
        """Updates of one group are one fused call: the same learner class in the same phase, with the same
        parameters taking gradients, and the same diagnostics."""
        loss = self.agent.loss
        trainable = tuple(name for name, p in loss.named_parameters() if p.requires_grad)
        return type(self.agent), loss.sr_frozen, loss.bc_coef, trainable, self.diagnostics


class Lockstep:
    """Runs ``k`` bodies in threads, one at a time, each with its own random generators; their updates
    are made together (:meth:`update`) once every running body waits on one.

    A body runs until it asks for an update or ends; the turn then goes to the next body that is
    neither waiting nor finished, and when none is left, the waiting updates are made by ``make_updates``
    (their results in their order) and the turn goes round again. Between turns each body's generators
    are saved and restored (:class:`~torchrl_esr.runs.sealed.PortableRNGState`), so what a body draws
    does not depend on the others: a body that ends early, or that runs at another step, still draws
    its own numbers.
    """

    def __init__(self, make_updates: Callable[[list[UpdateRequest]], list[Any]]):
        self.make_updates = make_updates
        self._turn_changed = threading.Condition()
        self._turn: int | None = None
        self._local = threading.local()
        self._generators: dict[int, dict] = {}
        self._waiting: dict[int, UpdateRequest] = {}
        self._results: dict[int, Any] = {}
        self._running: set[int] = set()

    @property
    def slot(self) -> int:
        """The calling body's index."""
        return self._local.slot

    def run(self, bodies: Sequence[Callable[[], Any]]) -> list[Any]:
        """Run ``bodies`` to their ends; their return values, or the first body's exception (by index)."""
        outcomes: list[tuple[bool, Any]] = [(False, None)] * len(bodies)

        def work(slot: int, body: Callable[[], Any]) -> None:
            self._local.slot = slot
            with self._turn_changed:
                self._turn_changed.wait_for(lambda: self._turn == slot)
            self._install(slot)
            try:
                outcomes[slot] = (True, body())
            except BaseException as error:
                outcomes[slot] = (False, error)
            finally:
                with self._turn_changed:
                    self._running.discard(slot)
                    self._pass_turn(slot)

        threads = [threading.Thread(target=work, args=(s, b), daemon=True) for s, b in enumerate(bodies)]
        with self._turn_changed:
            self._running = set(range(len(bodies)))
            self._turn = 0 if bodies else None
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
        for finished, outcome in outcomes:
            if not finished:
                raise outcome
        return [outcome for _, outcome in outcomes]

    def update(self, request: UpdateRequest) -> Any:
        """Hand the calling body's update to the pack; its result once the pack has made it."""
        slot = self.slot
        with self._turn_changed:
            self._waiting[slot] = request
            self._pass_turn(slot)
            self._turn_changed.wait_for(lambda: self._turn == slot)
        self._install(slot)
        result = self._results.pop(slot)
        if isinstance(result, BaseException):
            raise result
        return result

    def _install(self, slot: int) -> None:
        if slot in self._generators:
            PortableRNGState().load_state_dict(self._generators.pop(slot))

    def _pass_turn(self, slot: int) -> None:
        """(Holding the lock.) Save ``slot``'s generators and give the turn on: to the next running body
        that does not wait, else, once the waiting updates are made, to the first waiting one."""
        if slot in self._running:
            self._generators[slot] = PortableRNGState().state_dict()
        ready = sorted(s for s in self._running if s not in self._waiting)
        later = [s for s in ready if s > slot]
        if later or ready:
            self._turn = (later or ready)[0]
        elif self._waiting:
            self._make_waiting_updates()
            self._turn = min(self._running)
        else:
            self._turn = None
        self._turn_changed.notify_all()

    def _make_waiting_updates(self) -> None:
        slots = sorted(self._waiting)
        requests = [self._waiting.pop(s) for s in slots]
        try:
            results = self.make_updates(requests)
        except BaseException as error:
            results = [error] * len(slots)
        self._results.update(zip(slots, results))


class PackMember:
    """One seed's learner in a pack: the agent itself, but for :meth:`update`, which an ESR learner hands
    to the :class:`Lockstep` (with the action noise drawn now, from the seed's generators, as the agent's
    own update draws it); every other learner updates itself. Everything else is the agent's."""

    def __init__(self, agent: Any, lockstep: Lockstep):
        self._agent, self._lockstep = agent, lockstep

    def __getattr__(self, name: str) -> Any:
        return getattr(self._agent, name)

    def __setattr__(self, name: str, value: Any) -> None:
        if name in ("_agent", "_lockstep"):
            object.__setattr__(self, name, value)
        else:
            setattr(self._agent, name, value)

    def update(self, batch: TensorDictBase, *, diagnostics: bool = True) -> TensorDictBase | None:
        agent = self._agent
        if not getattr(agent, "fusable", False):
            return agent.update(batch, diagnostics=diagnostics)
        noise = agent.loss.action_noise(batch)
        return self._lockstep.update(UpdateRequest(agent, batch, noise, diagnostics))


def fuses_updates(device: torch.device) -> bool:
    """Whether a pack on ``device`` fuses its seeds' updates: on CUDA, where an update is launch-bound and one
    call replaces k sets of launches. Not on a CPU, where the fused call costs 1.1-1.3x the k updates made one
    by one (``benchmarks/results/seed_packing/``): there a pack makes each seed's update as its own run does,
    and its numbers equal the separate runs' exactly."""
    return device.type == "cuda"


def make_updates(requests: list[UpdateRequest], *, fuse: bool = True) -> list[TensorDictBase | None]:
    """The pack's updates: with ``fuse``, each group of alike updates (:meth:`UpdateRequest.group`) as one
    :func:`fused_update`; a group of one, or every update without ``fuse``, as the agent makes it alone."""
    groups: dict[tuple, list[int]] = {}
    for index, request in enumerate(requests):
        groups.setdefault(request.group() if fuse else index, []).append(index)
    results: list[TensorDictBase | None] = [None] * len(requests)
    for indices in groups.values():
        members = [requests[i] for i in indices]
        if len(members) == 1:
            alone = members[0]
            outcome = [alone.agent.update(alone.batch, diagnostics=alone.diagnostics, noise=alone.noise)]
        else:
            outcome = fused_update(members)
        for index, value in zip(indices, outcome):
            results[index] = value
    return results


def fused_update(requests: Sequence[UpdateRequest]) -> list[TensorDictBase | None]:
    """The updates of k ESR learners of one group as one vectorised call.

    The first learner's loss is the template: every learner's parameters and buffers (its loss's, and its
    actor's, which the loss calls directly) are stacked ``[k, ...]`` and the loss terms of
    :meth:`~torchrl_esr.train.esr_agent.ESRAgent.loss_terms` are ``vmap``-ped over them with the seeds'
    batches ``[k, B]`` and noise ``[k, 2B, A]``. The sum of the k totals is back-propagated once, through
    the stack into each learner's own parameters; then one Adam step over every learner's parameters
    (:func:`one_adam_step`) and each learner's targets.
    The numbers equal k separate updates to float rounding (a batched matmul adds in another order).
    """
    agents = [r.agent for r in requests]
    template = agents[0]
    stacked = torch.stack([_learner_state(agent) for agent in agents])  # [k, ...], differentiable
    batches = torch.stack([r.batch for r in requests])  # [k, B]
    noise = None if requests[0].noise is None else torch.stack([r.noise for r in requests])  # [k, 2B, A]
    diagnostics = requests[0].diagnostics

    def one_seed(state: TensorDictBase, batch: TensorDictBase, seed_noise: torch.Tensor | None) -> dict:
        with state["loss"].to_module(template.loss), state["actor"].to_module(template.loss.actor_network):
            template.loss.__dict__.pop("_cache", None)  # TorchRL's cached detached parameters are the template's
            values = template.loss_terms(batch, seed_noise, diagnostics)
            template.loss.__dict__.pop("_cache", None)
        return values

    values = torch.vmap(one_seed, in_dims=(0, 0, None if noise is None else 0), randomness="error")(
        stacked, batches, noise
    )  # name -> [k]
    for agent in agents:
        agent.optimizer.zero_grad(set_to_none=True)
    values.pop("total").sum().backward()
    one_adam_step([agent.optimizer for agent in agents])
    results = []
    for index, agent in enumerate(agents):
        agent.finish_update()
        seed_values = {name: value[index] for name, value in values.items()}
        results.append(TensorDict(seed_values, batch_size=[]).detach() if diagnostics else None)
    return results


def one_adam_step(optimizers: Sequence[torch.optim.Optimizer]) -> None:
    """The seeds' optimiser steps as one: a fused Adam over every seed's parameters, sharing each parameter's
    state with its seed's own optimiser (Adam is elementwise, so it is k independent Adams, and each seed's
    optimiser, checkpointed with its run, holds its state). Made once per phase (:func:`_combined_adam`);
    optimisers of other settings step one by one."""
    combined = _combined_adam(tuple(optimizers))
    if combined is not None and not _shares_state(combined, optimizers):  # a switch that kept an optimiser reset
        _combined_adam.cache_clear()  # some of its state (carry_optimizer_state): made again from theirs
        combined = _combined_adam(tuple(optimizers))
    if combined is None:
        for optimizer in optimizers:
            optimizer.step()
        return
    combined.step()
    for optimizer in optimizers:  # a parameter's first step made its state in the combined Adam
        for parameter in optimizer.param_groups[0]["params"]:
            if parameter in combined.state:
                optimizer.state[parameter] = combined.state[parameter]


def _shares_state(combined: torch.optim.Adam, optimizers: Sequence[torch.optim.Optimizer]) -> bool:
    """Each parameter's state in ``combined`` is its seed optimiser's (both absent before its first step)."""
    return all(
        combined.state.get(p) is optimizer.state.get(p)
        for optimizer in optimizers
        for p in optimizer.param_groups[0]["params"]
    )


@functools.lru_cache(maxsize=4)  # the seeds' optimisers of the phases a pack is in: a new set at the switch
def _combined_adam(optimizers: tuple[torch.optim.Optimizer, ...]) -> torch.optim.Adam | None:
    """One Adam over ``optimizers``' parameters with their settings and their state so far (``None`` unless
    each has one parameter group and all have the same settings)."""
    groups = [optimizer.param_groups for optimizer in optimizers]
    settings = [{k: v for k, v in group.items() if k != "params"} for seed_groups in groups for group in seed_groups]
    if any(len(seed_groups) != 1 for seed_groups in groups) or any(other != settings[0] for other in settings):
        return None
    combined = torch.optim.Adam([p for seed_groups in groups for p in seed_groups[0]["params"]], **settings[0])
    for optimizer in optimizers:
        for parameter, state in optimizer.state.items():
            combined.state[parameter] = state  # the same dict: each step reaches both
    return combined


def _learner_state(agent) -> TensorDictBase:
    """An ESR learner's parameters and buffers: its loss's, and its actor's (the loss samples the actor's
    network directly, so the actor's parameters live outside the loss's functional copies)."""
    loss = agent.loss
    return TensorDict({"loss": TensorDict.from_module(loss), "actor": TensorDict.from_module(loss.actor_network)})


class SeedStopped(Exception):
    """A seed's run stopped at a checkpoint on a stop request; the pack passes the signal on once every seed has."""


class PackStop(StopRequest):
    """The stop request each seed's run polls: the process's (a
    :class:`~torchrl_esr.train.stop.GracefulStop` installed in the main thread, where signals arrive);
    honouring it ends only the seed's thread (:class:`SeedStopped`), after its checkpoint."""

    def __init__(self, process_stop: StopRequest):
        self.process_stop = process_stop

    @property
    def requested(self) -> bool:
        return self.process_stop.requested

    def honour(self) -> None:
        if self.process_stop.requested:
            raise SeedStopped
