"""Cycles references and convergence series, EEVEE renders, for every comparison scene.
Run with a stage argument so the cheap renders come first: python3 refs.py {conv4|eevee|conv|ref}."""
import os
import sys

import harness
import scenes

MESHES = os.environ.get('LUCENT_MESHES', os.path.join(harness.ROOT, '..', 'shared', 'meshes'))
REF_SAMPLES = int(os.environ.get("FID_REF_SAMPLES", 1024))
CONV_SAMPLES = (4, 16, 64, 128)
EEVEE_SAMPLES = 64


def comparison_scenes():
    return scenes.all_scenes(os.path.abspath(MESHES))


def jobs(stage):
    sc = comparison_scenes()
    if stage == 'conv4':
        return [harness.job(s, 'cycles', 4) for s in sc]
    if stage == 'eevee':
        return [harness.job(s, 'eevee', EEVEE_SAMPLES) for s in sc]
    if stage == 'conv':
        return [harness.job(s, 'cycles', n) for s in sc for n in CONV_SAMPLES]
    if stage == 'ref':
        return [harness.job(s, 'cycles', REF_SAMPLES) for s in sc]
    raise ValueError(stage)


if __name__ == '__main__':
    for stage in sys.argv[1:]:
        harness.run(jobs(stage), log=os.path.join(harness.CACHE, f'refs_{stage}.log'))
        print('done', stage, flush=True)
