# Builds the web page with Trunk and publishes dist/ to GitHub Pages.
name: pages

on:
  push:
    branches: [main]
  workflow_dispatch:

permissions:
  contents: read
  pages: write
  id-token: write

concurrency:
  group: pages
  cancel-in-progress: true

jobs:
  build:
    runs-on: ubuntu-latest
    steps:
      - uses: actions/checkout@v4
      - uses: dtolnay/rust-toolchain@stable
        with:
          targets: wasm32-unknown-unknown
      - uses: actions/cache@v4
        with:
          path: |
            ~/.cargo/bin
            ~/.cargo/registry
            target
          key: pages-${{ runner.os }}-${{ hashFiles('Cargo.lock') }}
      - name: Install trunk and wasm-bindgen-cli (pinned)
        run: |
          trunk --version 2>/dev/null | grep -q '0\.21\.14' || cargo install --locked trunk@0.21.14
          wasm-bindgen --version 2>/dev/null | grep -q '0\.2\.130' || cargo install wasm-bindgen-cli@0.2.130
      - name: Check the library for wasm32
        run: cargo check --lib --target wasm32-unknown-unknown
      - name: Build the page
        run: trunk build --release
      - uses: actions/upload-pages-artifact@v3
        with:
          path: dist

  deploy:
    needs: build
    runs-on: ubuntu-latest
    environment:
      name: github-pages
      url: ${{ steps.deployment.outputs.page_url }}
    steps:
      - id: deployment
        uses: actions/deploy-pages@v4
