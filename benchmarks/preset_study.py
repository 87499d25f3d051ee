"""Studies of candidate preset settings on seeds that are never reported (100 and above).

A study is a set of named candidates (config overrides of BA2C or BOAC) run on some
environments for some seeds and steps. Each finished run is one small JSON file under
``docs/studies/data/<study>/`` (its settings, the learning curve every 256 env steps, a few
per-update metrics over training, wall time), written atomically, so a study is resumable:
runs with a file are skipped. The table printed compares the candidates per environment:
IQM over seeds of the final level (mean of the last tenth of the curve) and of the curve at
25.6k steps, with each seed's final level.

Run: ``python benchmarks/preset_study.py STUDY [--workers 2] [--seeds S ...] [--table-only]``;
the studies are defined in :data:`STUDIES` below (docs/presets.md reports them).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np

from ba2c.offpolicy.config import BOACConfig

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "docs" / "studies" / "data"
EVERY = 256
EARLY = 25_600
#: BOAC's early step (its runs are 50k).
EARLY_BOAC = 10_000

#: The 8 environments, in the order a whole-run study goes through them (a seed at a time):
#: the two the candidates move most first.
EVERY_ENV = (
    "HalfCheetah-v5",
    "Pendulum-v1",
    "Swimmer-v5",
    "InvertedDoublePendulum-v5",
    "Reacher-v5",
    "BipedalWalker-v3",
    "InvertedPendulum-v5",
    "MountainCarContinuous-v0",
)

#: Per-update metrics kept (every 10th update) in each run's file.
TRACED = (
    "action/std/p50",
    "pseudo_target/shift_unclipped/p90",
    "critic/value_std/p50",
    "critic/mse_value_vs_td_target",
    "advantage/scaling_factor",
)

#: The BOAC preset ``quick`` (docs/presets.md §7), for the studies run after it was frozen.
QUICK = BOACConfig.PRESETS["quick"]

STUDIES: dict[str, dict[str, Any]] = {
    # What each scale option does alone and together, FG actor and critic (BA2C).
    "ba2c-scale": {
        "algorithm": "ba2c",
        "envs": ("HalfCheetah-v5", "Pendulum-v1"),
        "seeds": (100, 101, 102),
        "steps": 102_400,
        "candidates": {
            "paper": {},
            "obs": {"normalize_observations": True},
            "obs+reward": {"normalize_observations": True, "normalize_rewards": True},
            "obs+reward+prior": {
                "normalize_observations": True,
                "normalize_rewards": True,
                "actor_prior_std": 0.3,
            },
            "obs+reward+window64": {
                "normalize_observations": True,
                "normalize_rewards": True,
                "actor_window": 64,
                "critic_window": 64,
            },
            "obs+reward+prior+window16": {
                "normalize_observations": True,
                "normalize_rewards": True,
                "actor_prior_std": 0.3,
                "actor_window": 16,
                "critic_window": 16,
            },
            "torch actor+obs+reward": {
                "actor": "torch",
                "normalize_observations": True,
                "normalize_rewards": True,
            },
            "torch actor x4+obs+reward": {
                "actor": "torch",
                "torch_steps": 4,
                "normalize_observations": True,
                "normalize_rewards": True,
            },
        },
    },
    # The late candidates: n-step targets (the advantages PPO's GAE gives it), with the
    # inputs and rewards on a unit scale; the whole 256k steps, where PPO overtakes.
    "ba2c-late": {
        "algorithm": "ba2c",
        "envs": ("HalfCheetah-v5", "Pendulum-v1"),
        "seeds": (100, 101, 102),
        "steps": 256_000,
        "candidates": {
            "torch actor+obs+nstep8": {
                "actor": "torch",
                "normalize_observations": True,
                "n_step": 8,
            },
            "obs+nstep8": {"normalize_observations": True, "n_step": 8},
            "obs+reward+beta_critic 0.05+nstep8": {
                "normalize_observations": True,
                "normalize_rewards": True,
                "beta_critic": 0.05,
                "n_step": 8,
            },
            "torch actor+obs+reward+beta_critic 0.05+nstep8": {
                "actor": "torch",
                "normalize_observations": True,
                "normalize_rewards": True,
                "beta_critic": 0.05,
                "n_step": 8,
            },
        },
    },
    # The n-step candidates on every other environment (one preset for all of them).
    "ba2c-envs": {
        "algorithm": "ba2c",
        "envs": (
            "Pendulum-v1",
            "Reacher-v5",
            "InvertedDoublePendulum-v5",
            "BipedalWalker-v3",
            "Swimmer-v5",
            "InvertedPendulum-v5",
            "MountainCarContinuous-v0",
        ),
        "seeds": (100,),
        "steps": 256_000,
        "candidates": {
            "torch actor+obs+nstep8": {
                "actor": "torch",
                "normalize_observations": True,
                "n_step": 8,
            },
            "obs+nstep8": {"normalize_observations": True, "n_step": 8},
        },
    },
    # Pendulum with the n-step candidates fell far behind the paper: which part does it?
    "ba2c-pendulum": {
        "algorithm": "ba2c",
        "envs": ("Pendulum-v1",),
        "seeds": (100,),
        "steps": 256_000,
        "candidates": {
            "obs": {"normalize_observations": True},
            "nstep8": {"n_step": 8},
            "nstep3": {"n_step": 3},
            "obs+nstep3": {"normalize_observations": True, "n_step": 3},
        },
    },
    # n-step pseudo targets stepping from the actor's current mean (not the one the
    # action was drawn around, which the actor has left over the n - 1 updates since).
    "ba2c-base": {
        "algorithm": "ba2c",
        "envs": ("Pendulum-v1", "HalfCheetah-v5"),
        "seeds": (100,),
        "steps": 256_000,
        "candidates": {
            "obs+nstep8, current base": {
                "normalize_observations": True,
                "n_step": 8,
                "pseudo_target_base": "current",
            },
        },
    },
    # Shorter n-step targets, which Pendulum keeps up with, on HalfCheetah.
    "ba2c-nstep": {
        "algorithm": "ba2c",
        "envs": ("HalfCheetah-v5",),
        "seeds": (100,),
        "steps": 256_000,
        "candidates": {
            "obs+nstep3": {"normalize_observations": True, "n_step": 3},
            "obs+nstep4, current base": {
                "normalize_observations": True,
                "n_step": 4,
                "pseudo_target_base": "current",
            },
        },
    },
    # Three-step targets with normalised observations on every environment.
    "ba2c-nstep3": {
        "algorithm": "ba2c",
        "envs": (
            "HalfCheetah-v5",
            "Pendulum-v1",
            "Reacher-v5",
            "InvertedDoublePendulum-v5",
            "BipedalWalker-v3",
            "Swimmer-v5",
            "InvertedPendulum-v5",
            "MountainCarContinuous-v0",
        ),
        "seeds": (100, 101, 102),
        "steps": 256_000,
        "candidates": {"obs+nstep3": {"normalize_observations": True, "n_step": 3}},
    },
    # The first 25.6k steps (the early bar) of the three environments where
    # observation scaling with three-step targets fell behind the paper's level there: which
    # of the two options costs the start, against the paper's settings on the same seeds.
    "ba2c-early": {
        "algorithm": "ba2c",
        "envs": ("Pendulum-v1", "Swimmer-v5", "InvertedDoublePendulum-v5"),
        "seeds": (100, 101, 102),
        "steps": 25_600,
        "candidates": {
            "paper": {},
            "obs": {"normalize_observations": True},
            "nstep3": {"n_step": 3},
            "obs+nstep3": {"normalize_observations": True, "n_step": 3},
            "nstep8": {"n_step": 8},
        },
    },
    # What moves the start with observation statistics frozen after 40 updates and
    # three-step targets (ba2c-frozen): a larger pseudo-target step, App. D's wider
    # exploration (beta_actor 0.07, expansion 5), the targets' delay (two steps:
    # InvertedDoublePendulum's start fell with three and eight, ba2c-early), the pseudo
    # targets stepped from the actor's current mean.
    "ba2c-early2": {
        "algorithm": "ba2c",
        "envs": ("Pendulum-v1", "Swimmer-v5", "InvertedDoublePendulum-v5"),
        "seeds": (100, 101, 102),
        "steps": 25_600,
        "candidates": {
            f"frozen obs+nstep{n}{suffix}": {
                "normalize_observations": True,
                "observation_stats_updates": 40,
                "n_step": n,
                **changes,
            }
            for n, suffix, changes in (
                (3, ", alpha 0.1", {"alpha": 0.1}),
                (3, ", beta_actor 0.07, expansion 5", {"beta_actor": 0.07, "expansion": 5.0}),
                (2, "", {}),
                (3, ", current base", {"pseudo_target_base": "current"}),
            )
        },
    },
    # Observation statistics frozen after a warm-up (40 updates: 10k steps of the 256
    # environments), with three-step targets, every environment: the running statistics
    # keep moving as the policy changes what it visits (Pendulum's cos(theta) narrows as it
    # learns to stand up), and the FG posterior was fitted to the old scale; raw inputs end
    # Pendulum higher but leave HalfCheetah low (ba2c-nstep3-raw, seed 100: 0.25 against
    # 1.14 with normalised inputs).
    "ba2c-frozen": {
        "algorithm": "ba2c",
        "envs": EVERY_ENV,
        "seeds": (100, 101, 102),
        "steps": 256_000,
        "candidates": {
            "obs frozen at 40 updates+nstep3": {
                "normalize_observations": True,
                "observation_stats_updates": 40,
                "n_step": 3,
            },
        },
    },
    # The frozen-statistics candidate with twice the pseudo-target step, the whole run:
    # alpha 0.1 lifted Pendulum's start (ba2c-early2, seed 100: -5.63 against -6.04).
    "ba2c-frozen-alpha": {
        "algorithm": "ba2c",
        "envs": EVERY_ENV,
        "seeds": (100, 101, 102),
        "steps": 256_000,
        "candidates": {
            "obs frozen at 40 updates+nstep3, alpha 0.1": {
                "normalize_observations": True,
                "observation_stats_updates": 40,
                "n_step": 3,
                "alpha": 0.1,
            },
        },
    },
    # Three-step targets on the raw observations, every environment, the whole run.
    "ba2c-nstep3-raw": {
        "algorithm": "ba2c",
        "envs": EVERY_ENV,
        "seeds": (100, 101, 102),
        "steps": 256_000,
        "candidates": {"nstep3": {"n_step": 3}},
    },
    # The preset tuned with its exploration narrowing over the run: on every environment
    # the actor's std reaches its floor beta_actor within the first 10-25% of a run
    # (ba2c-nstep3's action/std/p50), so the exploration std stays expansion x 0.05 for
    # the rest of it, and an online curve pays for that noise to the end (MountainCar's
    # action penalty, Reacher's control cost). The factor decays as alpha does (0.999
    # per update: 0.37 of it after 1000 updates).
    "ba2c-explore-decay": {
        "algorithm": "ba2c",
        "envs": EVERY_ENV,
        "seeds": (100, 101, 102),
        "steps": 256_000,
        "candidates": {
            "obs+nstep3, expansion decay 0.999": {
                "normalize_observations": True,
                "n_step": 3,
                "expansion_decay": 0.999,
            },
        },
    },
    # BOAC's start on Pendulum, second round: more updates per env step (SAC updates once
    # per step of its one environment; BOAC once per step of its 4) and a shorter warm-up.
    "boac-pendulum2": {
        "algorithm": "boac",
        "envs": ("Pendulum-v1",),
        "seeds": (100, 101, 102),
        "steps": 12_000,
        "candidates": {
            "4 updates per step": {"updates_per_step": 4},
            "2 updates per step, warm-up 256": {"updates_per_step": 2, "warmup_steps": 256},
            "4 updates per step, warm-up 256": {"updates_per_step": 4, "warmup_steps": 256},
        },
    },
    # BOAC's 10k level on Pendulum, third round: the updates per env step lift it (1:
    # -2.28, 2: -2.00, 4: -1.91, 4 with a warm-up of 256 steps: -1.87; SAC -1.59), and a
    # larger actor step was ahead at 10k in docs/offpolicy.md's studies; twice each.
    "boac-pendulum3": {
        "algorithm": "boac",
        "envs": ("Pendulum-v1",),
        "seeds": (100, 101, 102),
        "steps": 12_000,
        "candidates": {
            "8 updates per step, warm-up 256": {"updates_per_step": 8, "warmup_steps": 256},
            "4 updates per step, warm-up 256, alpha 1.0": {
                "updates_per_step": 4,
                "warmup_steps": 256,
                "alpha": 1.0,
            },
        },
    },
    # The same narrowing of the sampling, with the pseudo targets' std kept at the
    # undecayed expansion x s: in ba2c-explore-decay the narrower targets' std made every
    # late batch count as more precise for the actor's regression (Pendulum stalled,
    # BipedalWalker and InvertedPendulum fell back late).
    "ba2c-explore-sampling": {
        "algorithm": "ba2c",
        "envs": EVERY_ENV,
        "seeds": (100, 101, 102),
        "steps": 256_000,
        "candidates": {
            "obs+nstep3, sampling decay 0.999": {
                "normalize_observations": True,
                "n_step": 3,
                "expansion_decay": 0.999,
                "decay_target_std": False,
            },
        },
    },
    # The preset's settings with the paper's best actor/critic combination (Fig. 1a: the
    # PyTorch actor with the FG critic ends Pendulum at -1.62 and Reacher at -0.25, where
    # the FG pair ends at -1.92 and -0.28), on every environment.
    "ba2c-torch-actor": {
        "algorithm": "ba2c",
        "envs": EVERY_ENV,
        "seeds": (100, 101, 102),
        "steps": 256_000,
        "candidates": {
            "obs+nstep3, torch actor": {
                "normalize_observations": True,
                "n_step": 3,
                "actor": "torch",
            },
        },
    },
    # The walker with the PyTorch actor (ba2c-torch-actor: -0.55, every seed below SB3
    # PPO, where the FG actor ends at -0.13): the PyTorch actor's std is beta_actor from
    # the first update, so it explores with expansion x 0.05 all along; a wider factor.
    "ba2c-torch-walker": {
        "algorithm": "ba2c",
        "envs": ("BipedalWalker-v3",),
        "seeds": (100, 101, 102),
        "steps": 256_000,
        "candidates": {
            f"obs+nstep3, torch actor, expansion {e:g}": {
                "normalize_observations": True,
                "n_step": 3,
                "actor": "torch",
                "expansion": e,
            }
            for e in (6.0, 8.0)
        },
    },
    # The PyTorch actor with a narrowing exploration (ba2c-torch-actor is below SB3 PPO
    # on InvertedDoublePendulum, Reacher and MountainCar, where the FG actor's narrowing,
    # ba2c-explore-decay, helped). Its std is beta_actor throughout and its fit ignores the
    # targets' std, so the factor alone sets the exploration: 0.999 per update takes it from
    # 4 to 4 x 0.999^1000 = 1.47 over the 1,000 updates of a run (256 environments), so the
    # floor 0.25 is never reached, and the floor 0.5 holds it at 2 from update 693 (177k).
    "ba2c-torch-decay": {
        "algorithm": "ba2c",
        "envs": EVERY_ENV,
        "seeds": (100, 101, 102),
        "steps": 256_000,
        "candidates": {
            f"obs+nstep3, torch actor, decay 0.999 to {floor:g}": {
                "normalize_observations": True,
                "n_step": 3,
                "actor": "torch",
                "expansion_decay": 0.999,
                "expansion_floor": floor,
            }
            for floor in (0.25, 0.5)
        },
    },
    # BOAC on HalfCheetah, the critics' signal-to-noise: under random actions the std of
    # the scaled 8-step return is 0.26, below the critics' noise floor beta_critic 0.4, so
    # the one consistent signal a critic fits is the action cost, and the actor learns to
    # stand still. Values four times larger, or a noise floor four times lower.
    "boac-cheetah3": {
        "algorithm": "boac",
        "envs": ("HalfCheetah-v5",),
        "seeds": (100, 101, 102),
        "steps": 50_000,
        "candidates": {
            "value scale 0.4": {"value_scale": 0.4},
            "beta_critic 0.1": {"beta_critic": 0.1},
        },
    },
    # BOAC on HalfCheetah, optimism (option optimism): the actor follows the gradient of
    # the critics' mean plus k of their std, toward actions whose value is uncertain, on
    # the longer horizon (boac-cheetah4); none of ten settings left the standing start.
    # BOAC on Pendulum's start beyond boac-scale-alpha-pendulum (value_scale 1, alpha 1,
    # 2 updates: -1.618 at 10k, SAC's level -1.587): a smaller exploration std (expansion
    # 3 and 2; the curve is the training return, so a policy that explores less scores
    # closer to its mean). Four other levers ran on seed 100 only (boac-scale-stopped).
    # Levers on top of boac-scale-alpha-pendulum's value_scale 1, alpha 1, 2 updates
    # (-1.54 at 10k on Pendulum's seed 100), stopped after seed 100 where none beat it:
    # the actor forgetting its early, worse targets sooner (a window of 16 sites, -2.04),
    # 4 updates in place of 2 (-1.59, and twice as long), a larger step (alpha 2, -1.53),
    # and fewer envs (2: the same updates over half as many new transitions, -1.94).
    "boac-scale-stopped": {
        "algorithm": "boac",
        "envs": ("Pendulum-v1",),
        "seeds": (100,),
        "steps": 12_000,
        "candidates": {
            "value_scale 1, alpha 1, 2 updates, actor window 16": {
                "value_scale": 1.0,
                "alpha": 1.0,
                "updates_per_step": 2,
                "actor_window": 16,
            },
            "value_scale 1, alpha 1, 4 updates": {
                "value_scale": 1.0,
                "alpha": 1.0,
                "updates_per_step": 4,
            },
            "value_scale 1, alpha 2, 2 updates": {
                "value_scale": 1.0,
                "alpha": 2.0,
                "updates_per_step": 2,
            },
            "value_scale 1, alpha 1, 2 updates, 2 envs": {
                "value_scale": 1.0,
                "alpha": 1.0,
                "updates_per_step": 2,
                "n_envs": 2,
            },
        },
    },
    # The smaller exploration std of boac-scale-pendulum2 (expansion 3: -1.36 at 10k on
    # Pendulum's seed 100, against -1.54 with the default 4) on HalfCheetah, whose gait
    # needs exploration: does it still end >= 0.5?
    "boac-scale-expansion-cheetah": {
        "algorithm": "boac",
        "envs": ("HalfCheetah-v5",),
        "seeds": (100, 101, 102),
        "steps": 50_000,
        "candidates": {
            "value_scale 1, alpha 1, 2 updates, expansion 3": {
                "value_scale": 1.0,
                "alpha": 1.0,
                "updates_per_step": 2,
                "expansion": 3.0,
            },
        },
    },
    # The preset quick's reported HalfCheetah grid had two seeds of five standing still
    # (-0.167, 0.030) where scaled's five all ran: is that its rate on fresh study seeds,
    # and does the default exploration std (expansion 4) with quick's step and updates
    # keep every seed running? Pendulum's start with expansion 3.5 sits between the two.
    "boac-quick-seeds": {
        "algorithm": "boac",
        "envs": ("HalfCheetah-v5",),
        "seeds": (103, 104, 105, 106, 107),
        "steps": 50_000,
        "candidates": {
            "quick": QUICK,
            "quick, expansion 4": {**QUICK, "expansion": 4.0},
        },
    },
    # What is left of the goal on Pendulum and InvertedPendulum is the end at 50k
    # (quick's reported -0.824 against SAC's -0.725, 0.997 against 1.000): the curve is
    # the training return, whose actions carry expansion x the actor's std, and that std
    # sits at its floor beta_actor late in the run. Does a lower floor end higher?
    "boac-quick-floor": {
        "algorithm": "boac",
        "envs": ("Pendulum-v1", "InvertedPendulum-v5"),
        "seeds": (100, 101, 102),
        "steps": 50_000,
        "candidates": {
            "quick": QUICK,
            "quick, beta_actor 0.03": {**QUICK, "beta_actor": 0.03},
        },
    },
    "boac-scale-pendulum2": {
        "algorithm": "boac",
        "envs": ("Pendulum-v1",),
        "seeds": (100, 101, 102),
        "steps": 12_000,
        "candidates": {
            "value_scale 1, alpha 1, 2 updates, expansion 3": {
                "value_scale": 1.0,
                "alpha": 1.0,
                "updates_per_step": 2,
                "expansion": 3.0,
            },
            "value_scale 1, alpha 1, 2 updates, expansion 2": {
                "value_scale": 1.0,
                "alpha": 1.0,
                "updates_per_step": 2,
                "expansion": 2.0,
            },
        },
    },
    # The larger step of boac-scale-step (alpha 1 with value_scale 1: -1.674 at 10k on
    # Pendulum, the closest to SAC so far): does HalfCheetah keep its gait with it, and
    # does Pendulum's start rise further with alpha 2 or with 2 updates per step?
    "boac-scale-alpha-cheetah": {
        "algorithm": "boac",
        "envs": ("HalfCheetah-v5",),
        "seeds": (100, 101, 102),
        "steps": 50_000,
        "candidates": {"value_scale 1, alpha 1": {"value_scale": 1.0, "alpha": 1.0}},
    },
    "boac-scale-alpha-pendulum": {
        "algorithm": "boac",
        "envs": ("Pendulum-v1",),
        "seeds": (100, 101, 102),
        "steps": 12_000,
        "candidates": {
            "value_scale 1, alpha 2": {"value_scale": 1.0, "alpha": 2.0},
            "value_scale 1, alpha 1, 2 updates": {
                "value_scale": 1.0,
                "alpha": 1.0,
                "updates_per_step": 2,
            },
        },
    },
    # BOAC on Pendulum's start, the actor's step with the critics at value_scale 1: their
    # gradients are now informative, and the step normalisation may still sit at its cap
    # (HalfCheetah's shifts 0.03-0.09 against a clip of 0.25), so the cap and alpha set
    # how fast the actor follows them.
    "boac-scale-step": {
        "algorithm": "boac",
        "envs": ("Pendulum-v1",),
        "seeds": (100, 101, 102),
        "steps": 12_000,
        "candidates": {
            "value_scale 1, max_step_scale 100": {"value_scale": 1.0, "max_step_scale": 100.0},
            "value_scale 1, alpha 1": {"value_scale": 1.0, "alpha": 1.0},
        },
    },
    # BOAC on Pendulum's start with the critics at value_scale 1 (boac-critic-scale: at 10k
    # -1.56 and -2.08 on seeds 100 and 101, SAC's level -1.59): the update rate and the
    # warm-up, which lifted the default scale's start (boac-pendulum2, boac-pendulum3).
    "boac-scale-pendulum": {
        "algorithm": "boac",
        "envs": ("Pendulum-v1",),
        "seeds": (100, 101, 102),
        "steps": 12_000,
        "candidates": {
            "value_scale 1, 2 updates": {"value_scale": 1.0, "updates_per_step": 2},
            "value_scale 1, warm-up 256": {"value_scale": 1.0, "warmup_steps": 256},
            "value_scale 1, 2 updates, warm-up 256": {
                "value_scale": 1.0,
                "updates_per_step": 2,
                "warmup_steps": 256,
            },
        },
    },
    # BOAC, the critics' scale beyond 1 (boac-critic-scale, seed 100: value_scale 1 ends
    # HalfCheetah at 1.04 and reaches -1.56 at 10k on Pendulum, where Pendulum's critics at
    # about the default scale reach -2.35): does a larger scale lift Pendulum's start more?
    "boac-critic-scale2": {
        "algorithm": "boac",
        "envs": ("HalfCheetah-v5", "Pendulum-v1"),
        "seeds": (100, 101, 102),
        "steps": 50_000,
        "candidates": {"value_scale 2": {"value_scale": 2.0}},
    },
    # BOAC on HalfCheetah, the critics' scale. An FG-BNN 64-64 fitted block by block (256
    # rows, 20k transitions of HalfCheetah under N(0, 0.2) actions) to the immediate reward
    # learns its action gradient (finite differences of the simulator) with correlation
    # 0.96; fitted to a tenth of the reward (BOAC's value_scale = 1 - gamma) it reaches
    # 0.26, and its gradient is a fiftieth of the true one. With value_scale 1 the
    # pseudo-target shifts of a default run grow from below 2e-4 to 0.03-0.09 (p90, seed
    # 105, 10k steps). normalize_rewards divides the rewards by the warm-up's return std
    # (3.5 on HalfCheetah, 22.7 on Pendulum, gamma 0.9): with value_scale 2 Pendulum's
    # critics keep about their default scale (2 / 22.7 = 0.09 against 0.1) and
    # HalfCheetah's grow 5.7 times, one setting for both.
    "boac-critic-scale": {
        "algorithm": "boac",
        "envs": ("HalfCheetah-v5", "Pendulum-v1"),
        "seeds": (100, 101, 102),
        "steps": 50_000,
        "candidates": {
            "value_scale 1": {"value_scale": 1.0},
            "rewards normalised, value_scale 2": {"normalize_rewards": True, "value_scale": 2.0},
        },
    },
    # BOAC on HalfCheetah, the pseudo targets' step: in a default run (seed 105, 8k steps)
    # the shifts target - mean are below 2e-4 (p10-p90 of every block from 2k steps on)
    # while their clip kappa * S is 0.25. The critics' gradients are tiny, so the
    # normalisation c = 1 / std(S^2 g) hits its cap max_step_scale = 10 and the actor is
    # asked to stay where it is. With the cap out of reach the shifts have std alpha.
    "boac-step-cap": {
        "algorithm": "boac",
        "envs": ("HalfCheetah-v5",),
        "seeds": (100, 101, 102),
        "steps": 50_000,
        "candidates": {
            "max_step_scale 1e4": {"max_step_scale": 1e4},
            "max_step_scale 1e4, gamma 0.99": {"max_step_scale": 1e4, "gamma": 0.99},
        },
    },
    # BOAC with a PyTorch actor (option actor='torch'): in BA2C the PyTorch actor was the
    # lever that moved HalfCheetah (ba2c-torch-actor), and every FG-actor setting of BOAC
    # tried so far stands still there (boac-cheetah2..6). The same pseudo targets, one Adam
    # step per block instead of an EP site; with the default horizon and with gamma 0.99.
    "boac-torch-cheetah": {
        "algorithm": "boac",
        "envs": ("HalfCheetah-v5",),
        "seeds": (100, 101, 102),
        "steps": 50_000,
        "candidates": {
            "torch actor": {"actor": "torch"},
            "torch actor, gamma 0.99": {"actor": "torch", "gamma": 0.99},
        },
    },
    # ... and on Pendulum at 10k, with the update rate that came closest (boac-pendulum3).
    "boac-torch-pendulum": {
        "algorithm": "boac",
        "envs": ("Pendulum-v1",),
        "seeds": (100, 101, 102),
        "steps": 12_000,
        "candidates": {
            "torch actor": {"actor": "torch"},
            "torch actor, 4 updates, warm-up 256": {
                "actor": "torch",
                "updates_per_step": 4,
                "warmup_steps": 256,
            },
        },
    },
    "boac-cheetah6": {
        "algorithm": "boac",
        "envs": ("HalfCheetah-v5",),
        "seeds": (100, 101, 102),
        "steps": 50_000,
        "candidates": {
            f"gamma 0.99, optimism {k:g}": {"gamma": 0.99, "optimism": k} for k in (1.0, 3.0)
        },
    },
    # BOAC on HalfCheetah with the longer horizon (boac-cheetah4: gamma 0.99 ends at -0.05,
    # the default -0.09, still standing): SAC explores widely there before it takes off
    # (its curve at 10k is -0.22, below BOAC's), so a wider exploration floor
    # (beta_actor 0.2: S = 0.8); and the inputs at unit scale, BA2C's HalfCheetah lever.
    "boac-cheetah5": {
        "algorithm": "boac",
        "envs": ("HalfCheetah-v5",),
        "seeds": (100, 101, 102),
        "steps": 50_000,
        "candidates": {
            "gamma 0.99, beta_actor 0.2": {"gamma": 0.99, "beta_actor": 0.2},
            "gamma 0.99, obs": {"gamma": 0.99, "normalize_observations": True},
        },
    },
    # BOAC on HalfCheetah, the horizon: with gamma 0.9 a value looks about 10 steps (0.5 s)
    # ahead, and a gait pays only over several steps of coordinated actions, while the
    # action cost pays at once; SAC's HalfCheetah runs use 0.99 (boac-cheetah planned this
    # with normalised inputs and stopped before it ran; these are raw ones).
    "boac-cheetah4": {
        "algorithm": "boac",
        "envs": ("HalfCheetah-v5",),
        "seeds": (100, 101, 102),
        "steps": 50_000,
        "candidates": {"gamma 0.99": {"gamma": 0.99}},
    },
    # BOAC on HalfCheetah, second round, raw inputs (normalised ones ended lower,
    # boac-cheetah): the actor's std sits at its floor beta_actor from about 7k steps on
    # (boac-cheetah, seed 100), so its exploration std is expansion x 0.05 for the rest of
    # the run, where SAC's entropy target keeps its policy wide; and more updates per env
    # step, the one lever that moved Pendulum (boac-pendulum).
    "boac-cheetah2": {
        "algorithm": "boac",
        "envs": ("HalfCheetah-v5",),
        "seeds": (100, 101, 102),
        "steps": 50_000,
        "candidates": {
            "beta_actor 0.1": {"beta_actor": 0.1},
            "2 updates per step": {"updates_per_step": 2},
        },
    },
    # BOAC: the critics' signal-to-noise (beta_critic is fixed in critic units) and the
    # inputs' scale, on the task where it stands still, over its 50k steps.
    "boac-cheetah": {
        "algorithm": "boac",
        "envs": ("HalfCheetah-v5",),
        "seeds": (100, 101, 102),
        "steps": 50_000,
        "candidates": {
            "default": {},
            "obs": {"normalize_observations": True},
            "obs+reward, value scale 2.5": {
                "normalize_observations": True,
                "normalize_rewards": True,
                "value_scale": 2.5,
            },
            "obs, beta_actor 0.1": {"normalize_observations": True, "beta_actor": 0.1},
            "obs, gamma 0.99": {"normalize_observations": True, "gamma": 0.99},
        },
    },
    # BOAC's start on Pendulum (its 10k-step level against SAC's).
    "boac-pendulum": {
        "algorithm": "boac",
        "envs": ("Pendulum-v1",),
        "seeds": (100, 101, 102),
        "steps": 12_000,
        "candidates": {
            "default": {},
            "obs+reward, value scale 2.5": {
                "normalize_observations": True,
                "normalize_rewards": True,
                "value_scale": 2.5,
            },
            "2 updates per step": {"updates_per_step": 2},
            "gamma 0.99": {"gamma": 0.99},
        },
    },
}


def run_key(algorithm: str, env: str, seed: int, steps: int, overrides: dict[str, Any]) -> str:
    text = json.dumps([algorithm, env, seed, steps, overrides], sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def run_one(job: dict[str, Any]) -> str:
    """Train one run and write its result file; returns a one-line summary."""
    from ba2c.files import write_atomically

    started = time.perf_counter()
    algorithm, env, seed, steps = job["algorithm"], job["env"], job["seed"], job["steps"]
    from ba2c import BA2C, BOAC

    agent_class = BA2C if algorithm == "ba2c" else BOAC
    traces: dict[str, list[list[float]]] = {name: [] for name in TRACED}

    def watch(model: Any, info: dict[str, Any]) -> None:
        if model.num_updates % 10 == 0:
            for name in TRACED:
                value = info["metrics"].get(name)
                if value is not None:
                    traces[name].append([model.num_timesteps, float(value)])

    model = agent_class(env, seed=seed, **job["overrides"])
    model.learn(steps, callback=watch)
    curve = model.curve
    result = {
        "study": job["study"],
        "candidate": job["candidate"],
        "algorithm": algorithm,
        "env": env,
        "seed": seed,
        "steps": steps,
        "overrides": job["overrides"],
        "config": model.config.to_dict(),
        "curve_every": EVERY,
        "curve": [round(float(v), 6) for v in curve[EVERY - 1 :: EVERY]],
        "metrics": traces,
        "seconds": time.perf_counter() - started,
    }
    write_atomically(Path(job["path"]), json.dumps(result).encode())
    final = float(np.mean(curve[int(len(curve) * 0.9) :]))
    return f"{job['candidate']} | {env} | seed {seed}: final {final:.3f}"


def jobs_of(name: str) -> list[dict[str, Any]]:
    study = STUDIES[name]
    jobs = []
    # seed by seed: every environment's and candidate's first seed comes first
    for seed in study["seeds"]:
        for env in study["envs"]:
            for candidate, overrides in study["candidates"].items():
                key = run_key(study["algorithm"], env, seed, study["steps"], overrides)
                jobs.append(
                    {
                        "study": name,
                        "candidate": candidate,
                        "algorithm": study["algorithm"],
                        "env": env,
                        "seed": seed,
                        "steps": study["steps"],
                        "overrides": overrides,
                        "path": str(DATA / name / f"{key}.json"),
                    }
                )
    return jobs


def iqm(values: list[float]) -> float:
    from scipy.stats import trim_mean

    return float(trim_mean(np.asarray(values, dtype=np.float64), 0.25))


def table(name: str) -> str:
    study = STUDIES[name]
    early_step = EARLY if study["algorithm"] == "ba2c" else EARLY_BOAC
    lines = [
        f"study {name}: {study['algorithm']}, {study['steps']:,} steps, seeds "
        f"{', '.join(map(str, study['seeds']))}; IQM over seeds (final = mean of the "
        "curve's last tenth)",
        "",
        f"| candidate | env | final | at {early_step / 1000:g}k | seeds' finals | runs |",
        "|---|---|---|---|---|---|",
    ]
    for job_group in _grouped(jobs_of(name)):
        candidate, env, paths = job_group
        results = [json.loads(Path(p).read_text()) for p in paths if Path(p).exists()]
        if not results:
            lines.append(f"| {candidate} | {env} | - | - | - | 0/{len(paths)} |")
            continue
        finals = []
        early = []
        for result in results:
            curve = np.asarray(result["curve"])
            finals.append(float(np.mean(curve[int(len(curve) * 0.9) :])))
            early.append(float(curve[min(early_step // EVERY, len(curve)) - 1]))
        lines.append(
            f"| {candidate} | {env} | {iqm(finals):.3f} | {iqm(early):.3f} | "
            f"{', '.join(f'{v:.3f}' for v in finals)} | {len(results)}/{len(paths)} |"
        )
    return "\n".join(lines)


def _grouped(jobs: list[dict[str, Any]]) -> list[tuple[str, str, list[str]]]:
    groups: dict[tuple[str, str], list[str]] = {}
    for job in jobs:
        groups.setdefault((job["candidate"], job["env"]), []).append(job["path"])
    return [(c, e, paths) for (c, e), paths in groups.items()]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("study", choices=sorted(STUDIES))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--table-only", action="store_true")
    parser.add_argument(
        "--seeds",
        type=int,
        nargs="+",
        help="run only these of the study's seeds (e.g. one process per seed; the table "
        "shows every seed found)",
    )
    args = parser.parse_args(argv)
    study_seeds = STUDIES[args.study]["seeds"]
    unknown = sorted(set(args.seeds or ()) - set(study_seeds))
    if unknown:
        parser.error(
            f"--seeds {' '.join(map(str, unknown))}: not seeds of study {args.study!r} "
            f"(its seeds: {', '.join(map(str, study_seeds))})"
        )
    if not args.table_only:
        todo = [
            job
            for job in jobs_of(args.study)
            if not Path(job["path"]).exists() and (args.seeds is None or job["seed"] in args.seeds)
        ]
        (DATA / args.study).mkdir(parents=True, exist_ok=True)
        print(f"{len(todo)} runs to do", flush=True)
        with ProcessPoolExecutor(args.workers) as pool:
            for line in pool.map(run_one, todo):
                print(line, flush=True)
    print(table(args.study))
    return 0


if __name__ == "__main__":
    sys.exit(main())
