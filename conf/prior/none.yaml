# @package _global_
# No prior: every game plays at the cog and env.partner_mix values, as with the default
# (prior: null in conf/train.yaml); prior=none names it in a sweep beside prior=default.
prior: null
