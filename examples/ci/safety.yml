# GitHub Actions: gate merges on safespec, and sign what passes. Copy to
# .github/workflows/safety.yml.
#
# `safespec verify SPEC --artifact A` exits 0 when every property holds, 1 when one is violated
# or cannot be proven (the job fails), 2 when the spec or artifact is invalid or was tampered
# with (the job fails too). The JUnit report shows each property as a test case.
#
# Signing: create a key pair once with `safespec keygen --out keys`, store the contents of
# `keys/safespec.key` as the repository secret SAFESPEC_SIGNING_KEY, and ship `keys/safespec.pub`
# with the robot, which loads artifacts only through `Runtime::from_signed` (artifact bytes,
# `A.sig`, public key). With the secret set, verify.sh signs each artifact whose verdict is
# `holds` (writing `A.sig` next to it) and never one that fails; the signed artifacts are
# uploaded below for deployment. Without the secret (e.g. pull requests from forks) the gate
# runs unsigned.
name: safety
on: [push, pull_request]
jobs:
  verify:
    runs-on: ubuntu-latest
    steps:
      - uses: actions/checkout@v4
      - uses: dtolnay/rust-toolchain@stable
      - uses: Swatinem/rust-cache@v2
      - name: Build safespec
        run: cargo build --release --locked
      - name: Verify the shipped artifacts against their specs (and sign those that hold)
        run: examples/ci/verify.sh target/release/safespec
        env:
          SAFESPEC_SIGNING_KEY: ${{ secrets.SAFESPEC_SIGNING_KEY }}
          # Re-check the fresh signatures with the public key the robot trusts (commit it).
          SAFESPEC_TRUSTED_KEY: ${{ secrets.SAFESPEC_SIGNING_KEY != '' && 'keys/safespec.pub' || '' }}
      - name: Publish the JUnit report
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: safespec-junit
          path: target/safespec-junit/*.xml
      - name: Publish the signed artifacts for the robot
        if: success() && github.event_name == 'push'
        uses: actions/upload-artifact@v4
        with:
          name: safespec-signed-artifacts
          path: |
            examples/ci/*.artifact.json
            examples/ci/*.artifact.json.sig
          if-no-files-found: ignore
