//! The knowledge graph in formats other tools read: Graphviz DOT and GraphML (yEd, Gephi,
//! networkx). Nodes carry their id and the round that reached them; edges their action.

use std::fmt::Write;

use anyhow::Result;

use crate::harness::kg::KnowledgeGraph;

/// The export formats.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// Graphviz DOT.
    Dot,
    /// GraphML (XML).
    Graphml,
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The whole graph as text in `format`.
pub fn export(kg: &KnowledgeGraph, format: Format) -> Result<String> {
    let nodes = kg.node_count()?;
    let edges = kg.edges()?;
    let mut out = String::new();
    match format {
        Format::Dot => {
            out.push_str("digraph knowledge_graph {\n  node [shape=circle];\n");
            for n in 0..nodes {
                writeln!(out, "  n{n} [label=\"{n}\"];")?;
            }
            for e in &edges {
                writeln!(
                    out,
                    "  n{} -> n{} [label=\"{}\", action_id={}];",
                    e.from,
                    e.to,
                    e.action.replace('"', "\\\""),
                    e.action_id
                )?;
            }
            out.push_str("}\n");
        }
        Format::Graphml => {
            out.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
            out.push_str("<graphml xmlns=\"http://graphml.graphdrawing.org/xmlns\">\n");
            out.push_str(
                "  <key id=\"action\" for=\"edge\" attr.name=\"action\" attr.type=\"string\"/>\n",
            );
            out.push_str("  <key id=\"action_id\" for=\"edge\" attr.name=\"action_id\" attr.type=\"int\"/>\n");
            out.push_str("  <graph id=\"knowledge_graph\" edgedefault=\"directed\">\n");
            for n in 0..nodes {
                writeln!(out, "    <node id=\"n{n}\"/>")?;
            }
            for (i, e) in edges.iter().enumerate() {
                writeln!(
                    out,
                    "    <edge id=\"e{i}\" source=\"n{}\" target=\"n{}\"><data key=\"action\">{}</data><data key=\"action_id\">{}</data></edge>",
                    e.from,
                    e.to,
                    xml_escape(&e.action),
                    e.action_id
                )?;
            }
            out.push_str("  </graph>\n</graphml>\n");
        }
    }
    Ok(out)
}
