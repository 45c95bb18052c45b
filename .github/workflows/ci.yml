# Runs the project's CI entry point (.ci/run: the test suite, then a short
# Table 1 timing report) on a clean Ubuntu machine and keeps the reports.
name: ci

on:
  push:
  pull_request:

permissions:
  contents: read

concurrency:
  group: ci-${{ github.ref }}
  cancel-in-progress: true

jobs:
  test:
    runs-on: ubuntu-latest
    timeout-minutes: 60
    steps:
      - uses: actions/checkout@v4

      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"

      # The native kernels are compiled with the system C compiler (gcc on
      # the runner image); make creates the venv with this python3.
      - name: Show toolchain
        run: |
          python3 --version
          cc --version

      # The runner's user is not root: the cross toolchains of the export tests install here, through
      # sudo; QUADMPC_REQUIRE_TOOLCHAINS=1 makes a failed install fail the job (.ci/run exports it too, so
      # a test that would skip for a missing toolchain fails instead).
      - name: Install the cross toolchains
        run: sudo env QUADMPC_REQUIRE_TOOLCHAINS=1 sh .ci/install-toolchains.sh

      - name: Run .ci/run
        run: bash .ci/run
        env:
          PYTHON: python3

      - name: Upload reports
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: reports
          path: build/reports/
          if-no-files-found: warn
