# GitHub Actions: gate merges on safespec. Copy to .github/workflows/safety.yml.
#
# `safespec verify SPEC --artifact A` exits 0 when every property holds, 1 when one is violated
# or cannot be proven (the job fails), 2 when the spec or artifact is invalid or was tampered
# with (the job fails too). The JUnit report shows each property as a test case.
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
      - name: Verify the shipped artifacts against their specs
        run: examples/ci/verify.sh target/release/safespec
      - name: Publish the JUnit report
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: safespec-junit
          path: target/safespec-junit/*.xml
