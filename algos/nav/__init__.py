"""The A3C family for object-goal navigation: ``random``, ``a3c``, ``a3c-graph``, ``gve``,
``savn``, ``savn-gve``, ``foresi``, ``savn-foresi`` (thesis chapters 4 and 5).

One update, top to bottom (``workers.worker_episodes`` → ``workers._train_step``):

1. **sync**: the worker copies the shared model into its local copy.
2. **collect**: it plays whole training episodes on its cached env
   (``episode.act_episode``, no autograd; SAVN plays ``episode.run_episode`` under
   autograd, adapting its acting weights every few steps with ``savn.inner_step``) until
   the rollout holds at least 50 frames.
3. **advantages and loss**: ``episode.replay_loss`` replays the rollout as one padded LSTM
   batch: discounted returns with GAE(τ), the A3C loss (policy + value − entropy, weights
   in ``config.A3CParams``); ForeSI's critic attends over the episode (``foresi``).
4. **update**: gradients clipped, copied onto the shared model, one step of the shared
   Adam (Hogwild: no locks). ForeSI trains its sub-goal generator when its buffer of
   successful sub-goals is full (Algorithm 1, ``workers._train_generator``).
5. **log**: every episode's statistics reach the learner (``train._account``):
   progress.csv, TensorBoard, validation (``eval.evaluate_model``) → best.pt, latest.pt.

Modules: ``config`` (run configs, hyper-parameters), ``model`` (``NavNet``: encoder
features + target embedding → LSTM → actor and critic, with each method's parts),
``graph`` (GCN prior and GVE head), ``savn`` (learned loss, inner step), ``foresi``
(sub-goal generator, attention critic, noise schedule), ``episode`` (acting, the loss),
``workers``, ``train`` (``oih nav train``), ``eval`` (``oih nav eval``, value error),
``bench`` (``oih bench train --world nav``).
"""
