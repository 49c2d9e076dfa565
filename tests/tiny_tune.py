"""The smallest tuning file that tunes something: the paper's lambda[0] on two runs, two
generations of two candidates (a second or two)."""

TINY_TUNE = """[sweep]
samples = 2
[random]
"follower.pose[0]" = { uniform = [0.0, 0.2] }
[tune]
generations = 2
population = 2
[tune.gains]
"follower.lambda[0]" = { bounds = [0.5, 5.0] }
[cost]
weights = { rms_e_d = 1.0 }
"""
