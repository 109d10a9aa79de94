"""Tests of .ci/architecture.py on small inline examples: `python3 .ci/architecture.py --self-test`."""

import textwrap
import unittest

import architecture as arch


def crate(files):
    """Module graph of an in-memory crate: {"src/lib.rs": source, ...}."""
    files = {k: textwrap.dedent(v) for k, v in files.items()}
    modules, problems = arch.load_crate("src/lib.rs", read=files.__getitem__,
                                        exists=files.__contains__)
    assert not problems, problems
    return modules


def edges(files):
    return {(arch.module_name(a), arch.module_name(b))
            for a, b in arch.module_edges(crate(files))}


def cycles(files):
    found, _ = arch.module_cycles(crate(files))
    return [[arch.module_name(m) for m in comp] for comp, _ in found]


class Lexer(unittest.TestCase):
    def texts(self, src):
        return [t.text for t in arch.lex(src)]

    def test_comments_and_doc_comments_are_dropped(self):
        src = "a // crate::x\n/// crate::y\n/* crate::z /* nested */ still */ b //! crate::w\n"
        self.assertEqual(self.texts(src), ["a", "b"])

    def test_strings_are_one_token(self):
        toks = arch.lex('x("crate::a \\" }", r#"crate::b " {"#, b"{", br"}") y')
        strs = [t.text for t in toks if t.kind == arch.STR]
        self.assertEqual(strs, ['crate::a \\" }', 'crate::b " {', "{", "}"])
        self.assertEqual(toks[-1].text, "y")

    def test_chars_and_lifetimes(self):
        src = "fn f<'a>(x: &'a str) -> char { let c = '{'; let q = '\\''; b'}'; 'x' }"
        texts = self.texts(src)
        self.assertIn("'a", texts)
        self.assertEqual(texts.count("{"), 1)
        self.assertEqual(texts.count("}"), 1)

    def test_lines_are_counted_through_comments_and_strings(self):
        toks = arch.lex('/* a\nb */ "x\ny"\nz')
        self.assertEqual([t.line for t in toks], [2, 4])

    def test_dollar_crate_and_raw_identifiers(self):
        self.assertEqual(self.texts("$crate::a r#type"), ["$crate", "::", "a", "type"])


class CfgTest(unittest.TestCase):
    def pred(self, src):
        return arch._cfg_requires_test(arch.lex(src))

    def test_predicates(self):
        self.assertTrue(self.pred("test"))
        self.assertTrue(self.pred('all(test, feature = "x")'))
        self.assertTrue(self.pred("any(test, all(test, unix))"))
        self.assertFalse(self.pred("not(test)"))
        self.assertFalse(self.pred("any(test, unix)"))
        self.assertFalse(self.pred('feature = "test"'))
        self.assertFalse(self.pred("unix"))


class Paths(unittest.TestCase):
    def test_use_trees(self):
        got = edges({
            "src/lib.rs": "mod a; mod b; mod c; mod d;",
            "src/a.rs": "use crate::{b::{self, X as Y}, c::*};\npub(in crate::d) fn f() {}",
            "src/b.rs": "", "src/c.rs": "", "src/d.rs": "",
        })
        self.assertEqual(got, {("crate::a", "crate::b"), ("crate::a", "crate::c")})

    def test_paths_in_code_and_the_deepest_module(self):
        got = edges({
            "src/lib.rs": "mod a; mod b;",
            "src/a.rs": "fn f() { crate::b::inner::g(); let s = crate::b::S { x: 1 }; }",
            "src/b.rs": "pub mod inner;", "src/b/inner.rs": "",
        })
        self.assertEqual(got, {("crate::a", "crate::b::inner"), ("crate::a", "crate::b")})

    def test_comments_strings_and_tests_do_not_count(self):
        got = edges({
            "src/lib.rs": "mod a; mod b;",
            "src/a.rs": """
                //! see crate::b
                /// crate::b::X
                fn f() { let s = "crate::b::X"; }
                #[cfg(test)]
                mod tests { use crate::b::X; fn t() { crate::b::f(); } }
                #[cfg(test)]
                use crate::b::Y;
                #[cfg(all(test, unix))]
                fn g() { crate::b::h() }
            """,
            "src/b.rs": "",
        })
        self.assertEqual(got, set())

    def test_cfg_test_field_does_not_hide_the_rest(self):
        got = edges({
            "src/lib.rs": "mod a; mod b;",
            "src/a.rs": "struct S { #[cfg(test)] t: u8, b: crate::b::B }",
            "src/b.rs": "",
        })
        self.assertEqual(got, {("crate::a", "crate::b")})

    def test_test_only_file_modules_are_not_loaded(self):
        modules = crate({
            "src/lib.rs": "mod a;\n#[cfg(test)]\nmod tests;",
            "src/a.rs": "", "src/tests.rs": "use crate::a::X;",
        })
        self.assertEqual(sorted(modules), [(), ("a",)])

    def test_super_and_self(self):
        got = edges({
            "src/lib.rs": "mod a;",
            "src/a/mod.rs": "mod b; mod c; use self::b::X;",
            "src/a/b.rs": "use super::c::Y; fn f() { super::super::g() }",
            "src/a/c.rs": "mod inline { use super::Z; }",
        })
        self.assertEqual(got, {
            ("crate::a", "crate::a::b"), ("crate::a::b", "crate::a::c"), ("crate::a::b", "crate"),
        })

    def test_child_modules_by_their_names(self):
        got = edges({
            "src/lib.rs": "mod a; mod b; pub use a::X; fn f() { b::g(); std::mem::drop(1); }",
            "src/a.rs": "", "src/b.rs": "",
        })
        self.assertEqual(got, {("crate", "crate::a"), ("crate", "crate::b")})

    def test_nested_files_of_a_non_mod_rs_module(self):
        modules = crate({
            "src/lib.rs": "pub mod fault;", "src/fault.rs": "mod engine;",
            "src/fault/engine.rs": "",
        })
        self.assertEqual(modules[("fault", "engine")].file, "src/fault/engine.rs")

    def test_path_attribute(self):
        modules = crate({"src/lib.rs": '#[path = "other.rs"]\nmod a;', "src/other.rs": ""})
        self.assertEqual(modules[("a",)].file, "src/other.rs")

    def test_whole_file_under_cfg_test(self):
        modules = crate({"src/lib.rs": "mod a;", "src/a.rs": "#![cfg(test)]\nuse crate::X;"})
        self.assertEqual(sorted(modules), [()])


class Cycles(unittest.TestCase):
    def test_child_using_its_parent_is_no_cycle(self):
        self.assertEqual(cycles({
            "src/lib.rs": "mod a; pub struct Shared;",
            "src/a.rs": "use super::Shared; use crate::Shared as S;",
        }), [])

    def test_parent_importing_the_child_back_is_a_cycle(self):
        self.assertEqual(cycles({
            "src/lib.rs": "mod a; mod error; pub use a::Thing; pub use error::Error;",
            "src/a.rs": "use crate::Error;",
            "src/error.rs": "",
        }), [["crate", "crate::a"]])

    def test_siblings_through_the_defining_module_are_no_cycle(self):
        self.assertEqual(cycles({
            "src/lib.rs": "mod a; mod error; pub use a::Thing; pub use error::Error;",
            "src/a.rs": "use crate::error::Error;",
            "src/error.rs": "",
        }), [])

    def test_three_module_cycle_with_its_edges(self):
        found, _ = arch.module_cycles(crate({
            "src/lib.rs": "mod a; mod b; mod c;",
            "src/a.rs": "use crate::b::X;",
            "src/b.rs": "\nuse crate::c::Y;",
            "src/c.rs": "fn f() { crate::a::g() }",
            }))
        self.assertEqual(len(found), 1)
        comp, ties = found[0]
        self.assertEqual(comp, [("a",), ("b",), ("c",)])
        self.assertEqual([(a, b, line) for a, b, _, line in ties],
                         [(("a",), ("b",), 1), (("b",), ("c",), 2), (("c",), ("a",), 1)])

    def test_strongly_connected_components(self):
        comps = arch.strongly_connected(
            [1, 2, 3, 4, 5], [(1, 2), (2, 1), (2, 3), (3, 4), (4, 3), (5, 5)])
        self.assertEqual(sorted(sorted(c) for c in comps), [[1, 2], [3, 4], [5]])


class FileSize(unittest.TestCase):
    def test_lines_before_the_first_cfg_test(self):
        self.assertEqual(arch.lines_before_tests("a\nb\n#[cfg(test)]\nmod tests {}\n"), 2)
        self.assertEqual(arch.lines_before_tests("a\nb\n    #[cfg(test)]\n"), 2)
        self.assertEqual(arch.lines_before_tests("a\n#[cfg(not(test))]\nb\n"), 3)


class Lints(unittest.TestCase):
    def test_allowances_are_found_outside_comments(self):
        src = """
            // #[allow(clippy::too_many_lines)] is not the way
            #[allow(clippy::too_many_lines)]
            fn a() {}
            #[expect(dead_code, clippy::too_many_lines)]
            fn b() {}
            #[allow(clippy::too_many_arguments)]
            fn c() {}
        """
        self.assertEqual(arch.lint_allowances(textwrap.dedent(src)), [3, 5])


def metadata(deps, dev=()):
    """Fake `cargo metadata`: deps and dev are (from, to) pairs of crate names."""
    names = sorted({n for pair in list(deps) + list(dev) for n in pair})
    ident = {n: f"id-{n}" for n in names}
    workspace = [ident[n] for n in names if n.startswith("sbw")]
    packages = [{
        "id": ident[n], "name": n,
        "dependencies": [{"name": b, "kind": None} for a, b in deps if a == n]
        + [{"name": b, "kind": "dev"} for a, b in dev if a == n],
    } for n in names]
    nodes = [{"id": ident[n], "deps": [
        {"name": b, "pkg": ident[b], "dep_kinds": [{"kind": None, "target": None}]}
        for a, b in deps if a == n
    ] + [
        {"name": b, "pkg": ident[b], "dep_kinds": [{"kind": "dev", "target": None}]}
        for a, b in dev if a == n
    ]} for n in names]
    return {"packages": packages, "workspace_members": workspace, "resolve": {"nodes": nodes}}


class CrateGraph(unittest.TestCase):
    def test_layered_workspace_passes(self):
        problems, _ = arch.check_crate_graph(metadata(
            [("sbw-bus", "sbw-schemas"), ("sbw-sim", "sbw-controller"), ("sbw", "sbw-sim")],
            dev=[("sbw-controller", "sbw-plant"), ("sbw-schemas", "sbw-bus")]))
        self.assertEqual(problems, [])

    def test_transitive_transport_in_a_pure_core(self):
        problems, _ = arch.check_crate_graph(metadata(
            [("sbw-controller", "helper"), ("helper", "tokio-util"), ("tokio-util", "tokio")]))
        self.assertEqual(len(problems), 1)
        self.assertIn("sbw-controller -> helper -> tokio-util", problems[0])

    def test_upward_edge_and_unknown_crate(self):
        problems, _ = arch.check_crate_graph(metadata(
            [("sbw-bus", "sbw-runtime"), ("sbw-new", "sbw-bus")]))
        self.assertTrue(any("sbw-bus (layer" in p and "point down" in p for p in problems))
        self.assertTrue(any("sbw-new is in no layer" in p for p in problems))

    def test_same_layer_edge(self):
        problems, _ = arch.check_crate_graph(metadata([("sbw-controller", "sbw-plant")]))
        self.assertTrue(any("layers" in p for p in problems))
        self.assertTrue(any("other side of the bus" in p for p in problems))

    def test_nothing_depends_on_the_binary(self):
        problems, _ = arch.check_crate_graph(metadata([], dev=[("sbw-tests", "sbw")]))
        self.assertEqual(len(problems), 1)
        self.assertIn("binary crate", problems[0])


if __name__ == "__main__":
    unittest.main()
