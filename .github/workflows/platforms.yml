# The kit on every platform the README names: the same checks as .ci/other-pythons, on hosted runners.
# Not yet run (the project's CI is .ci/run on a Linux machine); see the README's support table.
name: platforms
on: [push, pull_request, workflow_dispatch]
jobs:
  kit:
    strategy:
      fail-fast: false
      matrix:
        os: [ubuntu-latest, macos-14, windows-2022]
        python: ["3.11", "3.12", "3.13"]
    runs-on: ${{ matrix.os }}
    env:
      BODYIMAGE_ACCEPT_PEPPER_LICENSE: "1"
      BODYIMAGE_INSTALL_PYTHON: "1"  # the installer's Python 3.9 through uv where none is there
      BODYIMAGE_FAST: "1"
    defaults:
      run:
        shell: bash
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: ${{ matrix.python }}
      - name: set up (the README's kit.py; no pybullet sdist may be built)
        run: python kit.py setup 2>&1 | tee setup.log; ! grep -E "Building wheel for (pybullet|qibullet)" setup.log
      - name: venv's bin
        run: |
          if [ "$RUNNER_OS" = Windows ]; then echo "BIN=.venv/Scripts" >> "$GITHUB_ENV"; else echo "BIN=.venv/bin" >> "$GITHUB_ENV"; fi
      - name: Pepper's meshes
        run: $BIN/bodyimage setup-pepper
      - name: render check (reference drawn by official pybullet on Linux)
        run: $BIN/bodyimage check-render
      - name: generate 50 samples
        run: $BIN/bodyimage generate --n 50 --seed 3 --out data/gen50.npz
      - name: lessons 04 and 05 under nbval
        run: $BIN/python -m pytest -q notebooks/04_histogram_gmm_threshold.ipynb notebooks/05_quantitative_evaluation.ipynb
      - name: the whole suite (Linux, 3.11: the README's test command)
        if: matrix.os == 'ubuntu-latest' && matrix.python == '3.11'
        run: python kit.py test
