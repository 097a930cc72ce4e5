//! The pest parser generated from `grammar/stl.pest`, and the user-facing names of its
//! rules (used in "expected ..." messages instead of `Debug`).

/// The generated parser; its `Rule` enum names the grammar's rules.
#[derive(pest_derive::Parser)]
#[grammar = "grammar/stl.pest"]
pub(crate) struct StlParser;

/// How a rule is named in an "expected ..." list.
pub(crate) fn rule_name(rule: Rule) -> &'static str {
    match rule {
        Rule::EOI => "end of file",
        Rule::WHITESPACE => "whitespace",
        Rule::ident_char | Rule::ident => "a name",
        Rule::infix_keyword => "a keyword",
        Rule::unit | Rule::unit_factor | Rule::unit_power | Rule::unit_annot => "a unit",
        Rule::number | Rule::literal => "a number",
        Rule::decl_chunk
        | Rule::decl
        | Rule::period_decl
        | Rule::signal_decl
        | Rule::param_decl
        | Rule::const_decl
        | Rule::let_decl
        | Rule::spec_decl
        | Rule::unit_decl
        | Rule::kw_unit
        | Rule::kw_period
        | Rule::kw_input
        | Rule::kw_output
        | Rule::kw_state
        | Rule::kw_disturbance
        | Rule::kw_param
        | Rule::kw_const
        | Rule::kw_let
        | Rule::kw_spec
        | Rule::role => "a declaration",

        Rule::range | Rule::kw_in => "`in`",
        Rule::kw_end => "`end`",
        Rule::kw_true
        | Rule::kw_false
        | Rule::expr
        | Rule::prefix
        | Rule::not_op
        | Rule::always_op
        | Rule::eventually_op
        | Rule::historically_op
        | Rule::once_op
        | Rule::neg_op
        | Rule::primary
        | Rule::paren
        | Rule::bound
        | Rule::time_literal
        | Rule::kw_always
        | Rule::kw_eventually
        | Rule::kw_historically
        | Rule::kw_once
        | Rule::kw_not => "an expression",
        Rule::infix
        | Rule::infix_op
        | Rule::iff_op
        | Rule::implies_op
        | Rule::or_op
        | Rule::and_op
        | Rule::until_op
        | Rule::release_op
        | Rule::since_op
        | Rule::le_op
        | Rule::ge_op
        | Rule::eq_op
        | Rule::lt_op
        | Rule::gt_op
        | Rule::add_op
        | Rule::sub_op
        | Rule::mul_op
        | Rule::div_op
        | Rule::kw_until
        | Rule::kw_release
        | Rule::kw_since
        | Rule::kw_and
        | Rule::kw_or
        | Rule::kw_implies
        | Rule::kw_iff => "an operator",
        Rule::interval => "an interval `[a, b]`",
        Rule::semi => "`;`",
        Rule::colon => "`:`",
        Rule::assign => "`=`",
        Rule::comma => "`,`",
        Rule::lbracket => "`[`",
        Rule::rbracket => "`]`",
        Rule::rparen => "`)`",
        // The fast rules' errors are never shown (see `grammar/stl.pest`); named as their
        // diagnostic counterparts all the same.
        Rule::fast_decls
        | Rule::fast_decl
        | Rule::fast_spec
        | Rule::fast_let
        | Rule::fast_signal
        | Rule::fast_value
        | Rule::fast_period
        | Rule::fast_unit_decl => "a declaration",
        Rule::fast_ident | Rule::fast_ident_char => "a name",
        Rule::fast_unit | Rule::fast_unit_factor => "a unit",
        Rule::fast_number | Rule::fast_literal => "a number",
        Rule::fast_expr
        | Rule::fast_prefix
        | Rule::fast_not
        | Rule::fast_neg
        | Rule::fast_temporal1
        | Rule::fast_t1_kw
        | Rule::fast_primary
        | Rule::fast_paren
        | Rule::fast_bound => "an expression",
        Rule::fast_infix | Rule::fast_binop | Rule::fast_temporal2 | Rule::fast_t2_kw => {
            "an operator"
        }
        Rule::fast_interval => "an interval `[a, b]`",
    }
}

#[cfg(test)]
mod tests;
