"""Inverse reinforcement learning in finite state spaces (thesis Section 2.8.1).

:mod:`salrl.irl.lp` — Ng & Russell's linear program (eqs. 2.8-2.10, 3.2-3.4). Apprenticeship
learning, the feature-expectation branch of IRL (Section 2.8.2), lives in :mod:`salrl.al`.
"""
