"""Scripts that regenerate the RL agents shipped in ``agents/data`` bit for bit.

* ``python -m mlid.shipped.pretrained`` -- ``pretrained_ppo.zip``;
* ``python -m mlid.shipped.humanlike`` -- ``humanlike_ppo.zip``.
"""
