"""`stlc lsp` end to end: the release binary started by pytest-lsp's client over stdio (the
client of the pygls project, independent of lsp-server), one session through the requests an
editor sends while a spec is written (issue 27)."""

import json
import os
import pathlib
import shutil
import subprocess

import pytest
import pytest_lsp
from lsprotocol import types
from pytest_lsp import ClientServerConfig, LanguageClient, client_capabilities

ROOT = pathlib.Path(__file__).resolve().parents[2]

# The binary of the `stlc_bin` fixture (conftest.py): scripts/python-tests.sh builds it and
# sets STLC_BIN. pytest-lsp's fixture needs the command when this module is imported.
STLC_BIN = os.environ.get("STLC_BIN", str(ROOT / "target" / "release" / "stlc"))

URI = (ROOT / "specs" / "warm_water.stl").as_uri()
TEXT = (ROOT / "specs" / "warm_water.stl").read_text()


@pytest_lsp.fixture(
    config=ClientServerConfig(server_command=[STLC_BIN, "lsp"]),
)
async def client(lsp_client: LanguageClient, stlc_bin: str):
    # `stlc_bin` fails the test with a clear message when the binary is missing.
    await lsp_client.initialize_session(
        types.InitializeParams(
            capabilities=client_capabilities("visual-studio-code"),
            initialization_options={"stlc": {"params": {"t_start": 300}}},
        )
    )
    yield
    await lsp_client.shutdown_session()


def position_of(needle: str, shift: int = 0) -> types.Position:
    """The position of `needle`'s first occurrence in TEXT (ASCII, so UTF-16 units are
    characters)."""
    at = TEXT.index(needle)
    line = TEXT.count("\n", 0, at)
    return types.Position(line=line, character=at - (TEXT.rfind("\n", 0, at) + 1) + shift)


async def open_and_wait(client: LanguageClient, text: str, version: int = 1):
    client.text_document_did_open(
        types.DidOpenTextDocumentParams(
            text_document=types.TextDocumentItem(
                uri=URI, language_id="stl", version=version, text=text
            )
        )
    )
    await client.wait_for_notification(types.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS)


@pytest.mark.asyncio
async def test_a_session_over_stdio(client: LanguageClient):
    await open_and_wait(client, TEXT)
    assert list(client.diagnostics[URI]) == []

    # One keystroke: `y` becomes `yy` in phi1; the diagnostic is the checker's, with a fix.
    at = position_of("y >= 40")
    client.text_document_did_change(
        types.DidChangeTextDocumentParams(
            text_document=types.VersionedTextDocumentIdentifier(uri=URI, version=2),
            content_changes=[
                types.TextDocumentContentChangePartial(
                    range=types.Range(start=at, end=at), text="y"
                )
            ],
        )
    )
    await client.wait_for_notification(types.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS)
    [unknown] = client.diagnostics[URI]
    assert unknown.code == "stlc::check::unknown_name"
    assert unknown.message.startswith("unknown name `yy`")
    actions = await client.text_document_code_action_async(
        types.CodeActionParams(
            text_document=types.TextDocumentIdentifier(uri=URI),
            range=unknown.range,
            context=types.CodeActionContext(diagnostics=[unknown]),
        )
    )
    [fix] = actions
    assert fix.title == "replace `yy` with `y`"
    [edit] = fix.edit.changes[URI]
    assert edit.new_text == "y" and edit.range == unknown.range

    # References and a refused rename.
    refs = await client.text_document_references_async(
        types.ReferenceParams(
            text_document=types.TextDocumentIdentifier(uri=URI),
            position=position_of("u : kW"),
            context=types.ReferenceContext(include_declaration=True),
        )
    )
    assert len(refs) == 5
    with pytest.raises(Exception, match="a declaration of that name exists already"):
        await client.text_document_rename_async(
            types.RenameParams(
                text_document=types.TextDocumentIdentifier(uri=URI),
                position=position_of("u : kW"),
                new_name="w",
            )
        )

    # Completion after a number compared with the power `u`: units of power only.
    completion = await client.text_document_completion_async(
        types.CompletionParams(
            text_document=types.TextDocumentIdentifier(uri=URI),
            position=position_of("0.001 kW", len("0.001 ")),
        )
    )
    items = completion.items if hasattr(completion, "items") else completion
    assert [i.label for i in items] == ["W", "kW", "MW"]

    tokens = await client.text_document_semantic_tokens_full_async(
        types.SemanticTokensParams(text_document=types.TextDocumentIdentifier(uri=URI))
    )
    assert len(tokens.data) % 5 == 0 and len(tokens.data) > 0

    # The editor applies the fix: the spec is clean again.
    client.text_document_did_change(
        types.DidChangeTextDocumentParams(
            text_document=types.VersionedTextDocumentIdentifier(uri=URI, version=3),
            content_changes=[
                types.TextDocumentContentChangePartial(range=edit.range, text=edit.new_text)
            ],
        )
    )
    await client.wait_for_notification(types.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS)
    assert list(client.diagnostics[URI]) == []

    # In a spec that checks, the hover of the param shows the override of
    # initializationOptions.
    hover = await client.text_document_hover_async(
        types.HoverParams(
            text_document=types.TextDocumentIdentifier(uri=URI),
            position=position_of("t_start, end", 2),
        )
    )
    assert "`300 s` (overridden)" in hover.contents.value

    # A changed setting re-publishes the diagnostics: an override of a param that does not
    # exist is the checker's error, with its suggestion.
    client.workspace_did_change_configuration(
        types.DidChangeConfigurationParams(settings={"stlc": {"params": {"t_strat": 300}}})
    )
    await client.wait_for_notification(types.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS)
    [param] = client.diagnostics[URI]
    assert param.code == "stlc::check::unknown_param"
    assert "did you mean `t_start`?" in param.message

    client.text_document_did_close(
        types.DidCloseTextDocumentParams(text_document=types.TextDocumentIdentifier(uri=URI))
    )
    await client.wait_for_notification(types.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS)
    assert list(client.diagnostics[URI]) == []


NVIM = shutil.which("nvim")


@pytest.mark.skipif(NVIM is None, reason="Neovim is not installed (`apt-get install neovim`)")
def test_neovim_headless(stlc_bin: str, tmp_path: pathlib.Path):
    # The shipped spec with one keystroke's error: `y` typed twice in phi1.
    spec = tmp_path / "warm_water.stl"
    spec.write_text(TEXT.replace("(y >= 40", "(yy >= 40"))
    out = tmp_path / "session.json"
    script = pathlib.Path(__file__).parent / "editors" / "nvim_session.lua"
    env = dict(os.environ, STLC_BIN=stlc_bin, STLC_SPEC=str(spec), STLC_OUT=str(out))
    subprocess.run(
        [NVIM, "--headless", "-u", "NONE", "-i", "NONE", "-c", f"luafile {script}"],
        env=env,
        check=True,
        timeout=120,
        stdin=subprocess.DEVNULL,
        capture_output=True,
    )
    session = json.loads(out.read_text())
    [unknown] = session["diagnostics"]
    assert unknown["code"] == "stlc::check::unknown_name"
    assert (unknown["line"], unknown["col"]) == (14, 34)
    assert "input `u`" in session["hover"]["contents"]["value"]
    assert session["definition"]["range"]["start"] == {"line": 3, "character": 6}
