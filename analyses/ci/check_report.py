#!/usr/bin/env python3
"""Checks a report page (index.html of a study output folder) with Python's
own HTML parser, independently of the Rust test (tests/report_index.rs):
every href/src resolves to a file inside the folder, no resource is loaded
from the network (no http(s) URL, no script, no CSS url()/@import), the
required sections exist and every <img> is a figure file. Prints a summary;
exits 1 on any problem.

usage: check_report.py DIR [--min-figures N]
"""
import argparse
import os
import sys
import urllib.parse
from html.parser import HTMLParser

REQUIRED_IDS = ["study", "subjects", "figures", "sections", "files"]


class Page(HTMLParser):
    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.links = []  # (tag, attr, value)
        self.ids = set()
        self.scripts = 0
        self.styles = []
        self._in_style = False
        self.imgs = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if "id" in a:
            self.ids.add(a["id"])
        if tag == "script":
            self.scripts += 1
        if tag == "style":
            self._in_style = True
        for k in ("href", "src", "srcset", "poster", "data"):
            if k in a and a[k] is not None:
                self.links.append((tag, k, a[k]))
        if tag == "img":
            self.imgs.append(a.get("src", ""))
        if "style" in a:
            self.styles.append(a["style"])

    def handle_endtag(self, tag):
        if tag == "style":
            self._in_style = False

    def handle_data(self, data):
        if self._in_style:
            self.styles.append(data)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("dir")
    ap.add_argument("--min-figures", type=int, default=1)
    args = ap.parse_args()
    root = os.path.realpath(args.dir)
    path = os.path.join(root, "index.html")
    problems = []
    with open(path, encoding="utf-8") as f:
        text = f.read()
    p = Page()
    p.feed(text)
    if p.scripts:
        problems.append(f"{p.scripts} <script> element(s)")
    for css in p.styles:
        low = css.lower()
        if "url(" in low or "@import" in low:
            problems.append("CSS loads a resource: " + css[:80])
    if "http://" in text.lower() or "https://" in text.lower():
        problems.append("an http(s) URL in the page")
    files = set()
    for tag, attr, value in p.links:
        if value.startswith("#"):
            if value[1:] not in p.ids:
                problems.append(f"<{tag} {attr}={value!r}>: no element with that id")
            continue
        u = urllib.parse.urlsplit(value)
        if u.scheme or u.netloc or value.startswith("/"):
            problems.append(f"<{tag} {attr}={value!r}>: not a relative path")
            continue
        target = os.path.realpath(os.path.join(root, urllib.parse.unquote(u.path)))
        if not target.startswith(root + os.sep):
            problems.append(f"<{tag} {attr}={value!r}>: outside the folder")
        elif not os.path.isfile(target):
            problems.append(f"<{tag} {attr}={value!r}>: no such file")
        else:
            files.add(target)
    for i in REQUIRED_IDS:
        if i not in p.ids:
            problems.append(f"section id={i!r} missing")
    bad_imgs = [s for s in p.imgs if not s.startswith("figures/")]
    if bad_imgs:
        problems.append(f"images outside figures/: {bad_imgs}")
    if len(p.imgs) < args.min_figures:
        problems.append(f"{len(p.imgs)} figures shown, expected at least {args.min_figures}")
    # Every figure file is shown or linked.
    fig_dir = os.path.join(root, "figures")
    if os.path.isdir(fig_dir):
        for name in sorted(os.listdir(fig_dir)):
            full = os.path.join(fig_dir, name)
            if os.path.isfile(full) and full not in files:
                problems.append(f"figures/{name} is neither shown nor linked")
    print(
        f"{path}: {len(text)} bytes, {len(p.links)} links ({len(files)} files), "
        f"{len(p.imgs)} figures, sections {sorted(i for i in p.ids if i in REQUIRED_IDS)}"
    )
    for pr in problems:
        print("PROBLEM:", pr)
    sys.exit(1 if problems else 0)


if __name__ == "__main__":
    main()
