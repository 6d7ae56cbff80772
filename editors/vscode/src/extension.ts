// The thin VS Code client of `stlc lsp`: it starts `<python> -m stlc lsp` and wires the
// `stlc.check` command to the server. Everything else (diagnostics, hover, formatting,
// symbols, navigation, completion) is the server's.
import * as vscode from "vscode";
import {
  ExecuteCommandRequest,
  LanguageClient,
  LanguageClientOptions,
  ServerOptions,
  TransportKind,
} from "vscode-languageclient/node";

let client: LanguageClient | undefined;

async function interpreter(): Promise<string> {
  const configured = vscode.workspace.getConfiguration("stlc").get<string>("interpreter", "");
  if (configured) {
    return configured;
  }
  // The Python extension's selected interpreter, when it is installed.
  const python = vscode.extensions.getExtension("ms-python.python");
  if (python) {
    try {
      if (!python.isActive) {
        await python.activate();
      }
      const details = python.exports?.settings?.getExecutionDetails?.();
      const command: string[] | undefined = details?.execCommand;
      if (command && command.length > 0) {
        return command[0];
      }
    } catch {
      // fall through to python3
    }
  }
  return process.platform === "win32" ? "python" : "python3";
}

async function start(context: vscode.ExtensionContext): Promise<void> {
  const python = await interpreter();
  const extra = vscode.workspace.getConfiguration("stlc").get<string[]>("serverArgs", []);
  const serverOptions: ServerOptions = {
    command: python,
    args: ["-m", "stlc", "lsp", ...extra],
    transport: TransportKind.stdio,
  };
  const clientOptions: LanguageClientOptions = {
    documentSelector: [
      { scheme: "file", language: "stl-spec" },
      { scheme: "untitled", language: "stl-spec" },
    ],
    synchronize: {
      // imported files changed on disk: the server re-checks the documents that import them
      fileEvents: vscode.workspace.createFileSystemWatcher("**/*.stl"),
    },
    outputChannelName: "stlc",
  };
  client = new LanguageClient("stlc", "stlc language server", serverOptions, clientOptions);
  await client.start();
  context.subscriptions.push(client);
}

export async function activate(context: vscode.ExtensionContext): Promise<void> {
  context.subscriptions.push(
    vscode.commands.registerCommand("stlc.check", async () => {
      const editor = vscode.window.activeTextEditor;
      if (!client || !editor || editor.document.languageId !== "stl-spec") {
        vscode.window.showWarningMessage("stlc: open a .stl file and put the cursor in a check");
        return;
      }
      await editor.document.save();
      const position = editor.selection.active;
      // The server runs `stlc check` in the background and reports progress itself.
      await client.sendRequest(ExecuteCommandRequest.type, {
        command: "stlc.check",
        arguments: [
          editor.document.uri.toString(),
          { line: position.line, character: position.character },
        ],
      });
    }),
    vscode.commands.registerCommand("stlc.restartServer", async () => {
      if (client) {
        await client.stop();
        client = undefined;
      }
      await start(context);
    }),
  );
  try {
    await start(context);
  } catch (err) {
    vscode.window.showErrorMessage(
      `stlc: cannot start \`python -m stlc lsp\` (${err}). Install it with ` +
        "`pip install 'stlc[lsp]'` or set `stlc.interpreter`.",
    );
  }
}

export async function deactivate(): Promise<void> {
  if (client) {
    await client.stop();
  }
}
