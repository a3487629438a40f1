"""The whole fidelity pipeline, in order; every render is cached (cache/), so a rerun only does
what changed. /usr/bin/python3 run.py [stage ...]; stages: fit refs sweep timing pixel report (default all).
Needs the module built in build/fid (or LUCENT_BUILD) and Blender 3.4 on PATH."""
import subprocess
import sys
import os

HERE = os.path.dirname(os.path.abspath(__file__))
STAGES = {
    'fit': [['fit_render.py'], ['fit_slabs.py']],
    'refs': [['refs.py', 'conv4', 'eevee', 'conv', 'ref']],
    'sweep': [['sweep.py']],
    'timing': [['timing.py']],
    'pixel': [['pixel.py']],
    'report': [['report.py']],
}

if __name__ == '__main__':
    for st in sys.argv[1:] or list(STAGES):
        for cmd in STAGES[st]:
            print('==', st, *cmd, flush=True)
            subprocess.run([sys.executable, os.path.join(HERE, cmd[0]), *cmd[1:]], cwd=HERE, check=True)
