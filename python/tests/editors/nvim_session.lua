-- A Neovim session with `stlc lsp` (test_lsp.py runs it headless): the server started
-- through `vim.lsp.start_client` (Neovim 0.7 and newer), the spec in $STLC_SPEC opened and
-- attached, its diagnostics awaited, a hover and a definition requested; what Neovim
-- received is written to $STLC_OUT as JSON, then Neovim quits.
local bin = os.getenv("STLC_BIN")
local spec = os.getenv("STLC_SPEC")
local out = os.getenv("STLC_OUT")
-- Long enough for a loaded machine; the server answers in milliseconds.
local timeout_ms = 20000

vim.cmd("edit " .. vim.fn.fnameescape(spec))
local buf = vim.api.nvim_get_current_buf()
local client = vim.lsp.start_client({
  name = "stlc",
  cmd = { bin, "lsp" },
  root_dir = vim.fn.fnamemodify(spec, ":h"),
})
vim.lsp.buf_attach_client(buf, client)
vim.wait(timeout_ms, function()
  return #vim.diagnostic.get(buf) > 0
end, 20)

local result = { diagnostics = {} }
for _, d in ipairs(vim.diagnostic.get(buf)) do
  table.insert(result.diagnostics, { code = d.code, line = d.lnum, col = d.col, message = d.message })
end
local uri = vim.uri_from_bufnr(buf)
local function request(method, line, character)
  local params = { textDocument = { uri = uri }, position = { line = line, character = character } }
  local answers = vim.lsp.buf_request_sync(buf, method, params, timeout_ms) or {}
  local answer = answers[client] or {}
  return answer.result or vim.NIL
end
-- `u` where it is used in `let off` (line 12), as the spec in specs/ is written.
result.hover = request("textDocument/hover", 11, 10)
result.definition = request("textDocument/definition", 11, 10)

local file = io.open(out, "w")
file:write(vim.fn.json_encode(result))
file:close()
vim.lsp.stop_client(client)
vim.cmd("qa!")
